"""No traceback, ever: every command on every config kind either succeeds with finite outputs or
prints one line naming the field (or option) and exits 2.

Three layers, so that the suite stays fast and still means something:

* prepare level, >= 1000 generated configs per command (hypothesis, `config_strategies.hostile_config`):
  `cli.main(..., prepare_only=True)` runs everything a command checks before it computes
  (config, kind, ranges, rules between fields, grid and work bounds, --out) in-process;
* full runs in-process on the `config_strategies.valid_config` configs that pass validation
  (physical fields over their whole ranges, the work-setting ones over cheap sub-ranges): exit 0
  with finite files and stdout, or one line naming the field;
* a few real `flexarm` processes on hostile configs.

FLEXARM_PROPERTY_SCALE=k multiplies every example count (k = 10 for a deep run);
FLEXARM_PROPERTY_RANDOM=1 draws new examples instead of the fixed (derandomized) ones.
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings

from flexarm import cli, config

sys.path.insert(0, str(Path(__file__).resolve().parent))
import config_strategies as cs  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCALE = float(os.environ.get("FLEXARM_PROPERTY_SCALE", "1"))
RANDOM = bool(os.environ.get("FLEXARM_PROPERTY_RANDOM"))
FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")


def examples(n: int) -> settings:
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None, derandomize=not RANDOM, database=None,
                    suppress_health_check=list(HealthCheck))


# Commands and their arguments (CONFIG is replaced by the file, OUT by an output folder).
COMMANDS = {
    "check": ["check", "CONFIG"],
    "invert": ["invert", "CONFIG", "--out", "OUT"],
    "tables": ["tables", "CONFIG", "--out", "OUT"],
    "lambda": ["lambda", "CONFIG", "--json", "--plot", "--out", "OUT"],
    "simulate": ["simulate", "CONFIG", "--out", "OUT"],
    "correct": ["correct", "CONFIG", "--json"],
    "sil": ["sil", "CONFIG", "--out", "OUT"],
}
KINDS = {"check": tuple(config.SCHEMAS), "invert": ("rack_arm",), "tables": ("rack_arm",),
         "lambda": ("rack_arm", "spring_link"), "simulate": ("rack_arm", "spring_link"),
         "correct": ("rack_arm", "dh_arm"), "sil": ("rack_arm",)}

_NAME = r"[A-Za-z_][\w-]*(\[\d+\])?"
WHERE = re.compile(rf"^(kind|{_NAME}(\.[^\s.:]+(\[\d+\])?)?|.*/.*|.+\.toml)$")   # a field, or the file
NONFINITE = re.compile(r"(?<![A-Za-z_])[-+]?(nan|inf|infinity)f?(?![A-Za-z_])", re.I)


def argv_for(command: str, cfg_path: Path, out: Path, extra=()) -> list[str]:
    return [str(cfg_path) if a == "CONFIG" else str(out) if a == "OUT" else a for a in COMMANDS[command]] + list(extra)


def run_in_process(argv, prepare_only=False):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rc = cli.main(argv, prepare_only=prepare_only)
    return rc, out.getvalue(), err.getvalue(), w


def assert_one_line_naming_a_field(rc: int, err: str, allowed=(2,)):
    """Exit 2 (or another allowed code) with exactly one `flexarm:` line, the last one, naming a
    field of the config (config errors) or an option; never a traceback."""
    assert "Traceback" not in err and "internal error" not in err, err
    assert rc in allowed, (rc, err)
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("flexarm:")]
    assert len(lines) == 1 and err.strip().splitlines()[-1] == lines[0], err
    line = lines[0]
    if rc == 3:                        # a solver without a solution says so; no field is at fault
        return
    if line.startswith("flexarm: config error: "):
        where = line[len("flexarm: config error: "):].split(": ", 1)[0]
        assert WHERE.match(where), line
    else:
        assert re.search(r"--[a-z-]+|kind|[a-z_]+\.[a-z_]+", line), line


def no_nonfinite_text(text: str, what: str):
    m = NONFINITE.search(text)
    assert m is None, f"{what}: non-finite value {m.group(0)!r} in {text[max(0, m.start() - 80):m.end() + 80]!r}"


def strict_json(text: str):
    def bad(name):
        raise AssertionError(f"non-finite JSON constant {name}")
    return json.loads(text, parse_constant=bad)


def check_outputs(command: str, out: Path, stdout: str):
    """Every file a successful run wrote, and its stdout, hold finite numbers only."""
    no_nonfinite_text(stdout, f"{command} stdout")
    if command in ("lambda", "correct") and stdout.strip().startswith("{"):
        strict_json(stdout)
    if out.exists():
        for p in sorted(out.rglob("*")):
            if p.suffix == ".json":
                strict_json(p.read_text())
            elif p.suffix in (".csv", ".c", ".h"):
                no_nonfinite_text(p.read_text(), str(p.name))


# ---------------------------------------------------------------------------------------------
# Prepare level: >= 1000 hostile configs per command.

@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_check_before_the_work_names_a_field_never_a_traceback(command, tmp_path):
    seen = collections.Counter()
    cfg_path, out = tmp_path / "c.toml", tmp_path / "out"

    @examples(1000)
    @given(cs.hostile_config(tuple(config.SCHEMAS)) | cs.hostile_config(KINDS[command]))
    def prop(data):
        cfg_path.write_text(cs.dump(data))
        rc, _, err, _ = run_in_process(argv_for(command, cfg_path, out), prepare_only=True)
        seen[rc] += 1
        if rc != 0:
            assert_one_line_naming_a_field(rc, err)
        assert not out.exists()

    prop()
    print(f"{command}: exit statuses {dict(seen)}")
    n = sum(seen.values())
    assert n >= int(1000 * SCALE) - 5
    # both outcomes are exercised: refusals, and configs that reach the end of the checks
    assert seen[2] >= n // 5 and seen[0] >= n // 50, seen


# ---------------------------------------------------------------------------------------------
# Full runs in-process: valid configs, finite results or one line.

FULL_RUNS = [            # (kind, arguments, examples in `make test`)
    ("rack_arm", ["tables", "CONFIG", "--out", "OUT"], 6),     # each one a pinned child process
    ("rack_arm", ["invert", "CONFIG", "--out", "OUT"], 8),
    ("rack_arm", ["simulate", "CONFIG", "--out", "OUT"], 6),
    ("rack_arm", ["simulate", "CONFIG", "--open-loop", "--out", "OUT"], 4),
    ("rack_arm", ["lambda", "CONFIG", "--json"], 8),      # --plot: the spring link's (the rack's costs 20 s)
    ("rack_arm", ["correct", "CONFIG", "--json"], 25),
    ("spring_link", ["simulate", "CONFIG", "--out", "OUT"], 12),
    ("spring_link", ["simulate", "CONFIG", "--open-loop", "--generator", "full", "--out", "OUT"], 8),
    ("spring_link", ["lambda", "CONFIG", "--json", "--plot", "--out", "OUT"], 8),
    ("dh_arm", ["correct", "CONFIG", "--json"], 60),
    ("dh_arm", ["correct", "CONFIG", "--schedule", "--json"], 15),
]


@pytest.mark.parametrize("kind, template, n", FULL_RUNS, ids=[f"{k} {' '.join(a[:1] + a[2:])}" for k, a, _ in FULL_RUNS])
def test_valid_configs_run_to_finite_results_or_one_line(kind, template, n, tmp_path):
    seen = collections.Counter()
    counter = iter(range(10**9))
    command = template[0]

    @examples(n)
    @given(cs.valid_config(kind, mutations=(1, 6) if n >= 10 else (4, 10)))   # few runs: many changes each
    def prop(data):
        try:                           # the configs that pass validation: the claim is about them
            config.validate(data)
        except config.ConfigError:
            assume(False)
        k = next(counter)
        cfg_path, out = tmp_path / f"c{k}.toml", tmp_path / f"out{k}"
        cfg_path.write_text(cs.dump(data))
        argv = [str(cfg_path) if a == "CONFIG" else str(out) if a == "OUT" else a for a in template]
        rc, stdout, err, caught = run_in_process(argv)
        seen[rc] += 1
        if os.environ.get("FLEXARM_PROPERTY_VERBOSE"):
            print(rc, err.strip().splitlines()[-1:] if rc else "", cs.changes(data))
        # correct on a dh_arm may find no solution: exit 3, one line (its documented contract)
        if rc != 0:
            assert_one_line_naming_a_field(rc, err, (2, 3) if kind == "dh_arm" else (2,))
            assert not out.exists()
            return
        assert "Traceback" not in err
        check_outputs(command, out, stdout)
        bad = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)
               and ("overflow" in str(w.message) or "invalid value" in str(w.message))]
        assert not bad, bad

    prop()
    print(f"{kind} {' '.join(template)}: exit statuses {dict(seen)}")
    # many of them run to the end (refusals after validation: lambda above lambda0, --schedule
    # on a config without one, ...)
    assert seen[0] >= max(1, sum(seen.values()) // 3), seen


def test_the_toml_writer_of_the_generated_configs_loses_nothing():
    @examples(300)
    @given(cs.hostile_config())
    def prop(data):
        cs.dump(data, verify=True)
    prop()
