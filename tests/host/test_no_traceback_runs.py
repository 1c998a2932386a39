"""No traceback, ever, on the full runs: the generated configs that pass validation (physical
fields over their whole ranges, the work-setting ones over cheap sub-ranges, tests/host/hostile.py
`valid_config`) run in-process to exit 0 with finite files and stdout, or end in one line
naming the field (exit 2; exit 3 where a solver may find no solution). The checks before the
work, on >= 1000 hostile configs per command, are test_no_traceback.py (a file of its own so
that the two run on two workers).

FLEXARM_PROPERTY_SCALE=k multiplies every example count; FLEXARM_PROPERTY_RANDOM=1 draws new
examples; FLEXARM_PROPERTY_VERBOSE=1 prints each one.
"""

from __future__ import annotations

import collections
import os

import pytest
from hypothesis import assume, given

from flexarm import config

FULL_RUNS = [  # (kind, arguments, examples in `make test`)
    ("rack_arm", ["tables", "CONFIG", "--out", "OUT"], 6),  # each one a pinned child process
    ("rack_arm", ["invert", "CONFIG", "--out", "OUT"], 8),
    ("rack_arm", ["invert", "CONFIG", "--fastest", "--out", "OUT"], 6),
    ("rack_arm", ["simulate", "CONFIG", "--out", "OUT"], 6),
    ("rack_arm", ["simulate", "CONFIG", "--open-loop", "--out", "OUT"], 4),
    ("rack_arm", ["simulate", "CONFIG", "--plant", "fe", "--truth", "TRUTH", "--out", "OUT"], 8),
    ("rack_arm", ["lambda", "CONFIG", "--json"], 5),  # --plot: the spring link's (the rack's costs 20 s)
    ("rack_arm", ["correct", "CONFIG", "--json"], 25),
    ("spring_link", ["simulate", "CONFIG", "--out", "OUT"], 8),
    ("spring_link", ["simulate", "CONFIG", "--open-loop", "--generator", "full", "--out", "OUT"], 8),
    ("spring_link", ["lambda", "CONFIG", "--json", "--plot", "--out", "OUT"], 8),
    ("dh_arm", ["tables", "CONFIG", "--out", "OUT"], 6),  # the joint set; each a pinned child process
    ("dh_arm", ["correct", "CONFIG", "--json"], 60),
    ("dh_arm", ["correct", "CONFIG", "--schedule", "--json"], 15),
]


@pytest.mark.parametrize(
    "kind, template, n", FULL_RUNS, ids=[f"{k} {' '.join(a[:1] + a[2:])}" for k, a, _ in FULL_RUNS]
)
def test_valid_configs_run_to_finite_results_or_one_line(kind, template, n, tmp_path, hostile):
    seen: collections.Counter = collections.Counter()
    counter = iter(range(10**9))
    command = template[0]

    # few runs: many changes each; with a --truth file the truth is what changes
    mutations = (0, 2) if "TRUTH" in template else (1, 6) if n >= 10 else (4, 10)

    @hostile.examples(n)
    @given(hostile.valid_config(kind, mutations=mutations), hostile.valid_truth_file())
    def prop(data, truth):
        try:  # the configs that pass validation: the claim is about them
            config.validate(data)
        except config.ConfigError:
            assume(False)
        k = next(counter)
        cfg_path, out = tmp_path / f"c{k}.toml", tmp_path / f"out{k}"
        cfg_path.write_text(hostile.dump(data))
        truth_path = tmp_path / f"truth{k}.toml"
        truth_path.write_text(truth)
        names = {"CONFIG": str(cfg_path), "OUT": str(out), "TRUTH": str(truth_path)}
        argv = [names.get(a, a) for a in template]
        rc, stdout, err, caught = hostile.run_in_process(argv)
        seen[rc] += 1
        if os.environ.get("FLEXARM_PROPERTY_VERBOSE"):
            print(rc, err.strip().splitlines()[-1:] if rc else "", hostile.changes(data))
        # correct on a dh_arm may find no solution: exit 3, one line (its documented contract)
        if rc != 0:
            hostile.assert_one_line_naming_a_field(rc, err, (2, 3) if kind == "dh_arm" else (2,))
            assert not out.exists()
            return
        assert "Traceback" not in err
        hostile.check_outputs(command, out, stdout)
        bad = [
            str(w.message)
            for w in caught
            if issubclass(w.category, RuntimeWarning)
            and ("overflow" in str(w.message) or "invalid value" in str(w.message))
        ]
        assert not bad, bad

    prop()
    print(f"{kind} {' '.join(template)}: exit statuses {dict(seen)}")
    # the cheap base passes validation: at least half the examples run (a rule that refuses it
    # would silently leave the command untested otherwise)
    assert sum(seen.values()) >= max(1, int(n * hostile.SCALE) // 2), seen
    # many of them run to the end (refusals after validation: lambda above lambda0, --schedule
    # on a config without one, ...)
    assert seen[0] >= max(1, sum(seen.values()) // 3), seen
