"""Test helper (not a test module): the full runs of the no-traceback property. The generated
configs that pass validation (physical the generated configs that pass validation (physical
fields over their whole ranges, the work-setting ones over cheap sub-ranges, tests/host/hostile.py
`valid_config`) run in-process to exit 0 with finite files and stdout, or end in one line
naming the field (exit 2; exit 3 where a solver may find no solution). FULL_RUNS lists them;
the tests are test_full_runs_COMMAND.py, one file a command so that pytest-xdist's loadfile
spreads them over the workers, and test_full_runs.py holds the count per command and kind.
The checks before the work, on >= 1000 hostile configs per command, are test_no_traceback.py.

FLEXARM_PROPERTY_SCALE=k multiplies every example count; FLEXARM_PROPERTY_RANDOM=1 draws new
examples; FLEXARM_PROPERTY_VERBOSE=1 prints each one.
"""

from __future__ import annotations

import collections
import os
import shutil

from hypothesis import given


# (kind, arguments, examples in `make test`). At least 1000 full runs per command and config kind
# (test_every_command_and_kind_gets_1000_full_runs); the variants of a command share them.
# NOPLOT: `--no-plot` but on every 10th example (where a plot is the run's only cost beyond the
# numbers, 80-95 % of a short run); PLOT: `--plot` on every 10th example, nothing otherwise.
# The fraction of FULL_RUNS that `make test` runs (and a plain pytest run): 0.2, 200 per command
# and kind; `make test-deep` sets FLEXARM_FULL_RUNS_DEPTH=1 (all of them, about an hour on 2
# cores, docs/testing.md). FLEXARM_PROPERTY_SCALE multiplies on top.
DEPTH = float(os.environ.get("FLEXARM_FULL_RUNS_DEPTH", "0.2"))


def depth(n: int) -> int:
    """The examples a full-run test makes of its n (at least one)."""
    return max(1, round(n * DEPTH))


FULL_RUNS = [
    ("rack_arm", ["tables", "CONFIG", "--out", "OUT"], 10),  # the pinned child process, 2.5 s each
    ("rack_arm", ["tables", "CONFIG", "--numeric-env", "native", "--out", "OUT"], 990),  # in-process
    ("rack_arm", ["invert", "CONFIG", "NOPLOT", "--out", "OUT"], 500),
    ("rack_arm", ["invert", "CONFIG", "--fastest", "NOPLOT", "--out", "OUT"], 500),
    ("rack_arm", ["simulate", "CONFIG", "NOPLOT", "--out", "OUT"], 350),
    ("rack_arm", ["simulate", "CONFIG", "--open-loop", "NOPLOT", "--out", "OUT"], 300),
    ("rack_arm", ["simulate", "CONFIG", "--plant", "fe", "--truth", "TRUTH", "NOPLOT", "--out", "OUT"], 350),
    ("rack_arm", ["lambda", "CONFIG", "--json"], 995),
    ("rack_arm", ["lambda", "CONFIG", "--json", "--plot", "--out", "OUT"], 5),  # its locus plot: 9 s each
    ("rack_arm", ["correct", "CONFIG", "--json"], 1000),
    ("rack_arm", ["check", "CONFIG"], 1000),
    ("spring_link", ["simulate", "CONFIG", "NOPLOT", "--out", "OUT"], 500),
    ("spring_link", ["simulate", "CONFIG", "--open-loop", "--generator", "full", "NOPLOT", "--out", "OUT"], 500),
    ("spring_link", ["lambda", "CONFIG", "--json", "PLOT", "--out", "OUT"], 1000),
    ("spring_link", ["check", "CONFIG"], 1000),
    ("dh_arm", ["tables", "CONFIG", "--out", "OUT"], 10),  # the joint set; the pinned child process
    ("dh_arm", ["tables", "CONFIG", "--numeric-env", "native", "--out", "OUT"], 990),
    ("dh_arm", ["correct", "CONFIG", "--json"], 700),
    ("dh_arm", ["correct", "CONFIG", "--schedule", "--json"], 300),
    ("dh_arm", ["check", "CONFIG"], 1000),
]
PLOTTED_EVERY = 10


def _argv(template, k, names):
    """The command line of example k: NOPLOT and PLOT resolved, the file names put in."""
    plotted = k % PLOTTED_EVERY == 0
    argv = []
    for a in template:
        if a == "NOPLOT":
            argv += [] if plotted else ["--no-plot"]
        elif a == "PLOT":
            argv += ["--plot"] if plotted else []
        else:
            argv.append(names.get(a, a))
    return argv


def of(command: str) -> list:
    """The FULL_RUNS rows of one command, with their test ids."""
    rows = [r for r in FULL_RUNS if r[1][0] == command]
    return rows, [f"{k} {' '.join([a[0], *a[2:]])}" for k, a, _ in rows]


def check_full_runs(kind, template, n, tmp_path, hostile):
    """Run `template` on n generated valid configs of `kind` and judge each (the module doc)."""
    seen: collections.Counter = collections.Counter()
    counter = iter(range(10**9))
    command = template[0]

    # many changes each; with a --truth file the truth is what changes
    mutations = (0, 2) if "TRUTH" in template else (1, 6)

    @hostile.examples(depth(n))
    @given(hostile.valid_config(kind, mutations=mutations), hostile.valid_truth_file())
    def prop(data, truth):
        hostile.assume_valid(data)
        k = next(counter)
        cfg_path, out = tmp_path / f"c{k}.toml", tmp_path / f"out{k}"
        cfg_path.write_text(hostile.dump(data))
        truth_path = tmp_path / f"truth{k}.toml"
        truth_path.write_text(truth)
        names = {"CONFIG": str(cfg_path), "OUT": str(out), "TRUTH": str(truth_path)}
        argv = _argv(template, k, names)
        try:
            judge(argv, *hostile.run_in_process(argv), out, data)
        finally:  # a thousand runs: keep the folder small
            cfg_path.unlink()
            truth_path.unlink()
            shutil.rmtree(out, ignore_errors=True)

    def judge(argv, rc, stdout, err, caught, out, data):
        seen[rc] += 1
        if os.environ.get("FLEXARM_PROPERTY_VERBOSE"):
            print(rc, err.strip().splitlines()[-1:] if rc else "", hostile.changes(data))
        # exit 3, one line: a solver stopped without a solution (the CLI's documented contract:
        # correct on a dh_arm, an inverse whose transform overflows on its contour's nodes)
        if rc != 0:
            hostile.assert_one_line_naming_a_field(rc, err, (2, 3))
            assert not out.exists()
            return
        assert "Traceback" not in err
        hostile.check_outputs(command, out, stdout)
        if "NOPLOT" in template:  # the flags do what they say
            assert bool(list(out.glob("*.png"))) == ("--no-plot" not in argv)
        if "PLOT" in template:
            assert bool(list(out.glob("*.png"))) == ("--plot" in argv)
        hostile.assert_no_numeric_warnings(caught)

    prop()
    print(f"{kind} {' '.join(template)}: exit statuses {dict(seen)}")
    # every example ran the command (hypothesis counts only the ones that pass validation)
    assert sum(seen.values()) >= max(1, int(depth(n) * hostile.SCALE)), seen
    # many of them run to the end (refusals after validation: lambda above lambda0, --schedule
    # on a config without one, ...)
    assert seen[0] >= max(1, sum(seen.values()) // 3), seen
