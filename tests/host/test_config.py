"""Config validation: every kind of bad input names its field, exits 2 and writes nothing."""

import copy
import math
import subprocess
import sys
import tomllib

import pytest

from flexarm import config
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"


def default_data():
    return tomllib.loads(DEFAULT.read_text())


def test_default_config_is_valid_and_matches_design():
    cfg = config.load(DEFAULT)
    b = cfg.beam
    EI = b.youngs_modulus * b.width * b.thickness**3 / 12
    rhoA = b.density * b.width * b.thickness
    assert EI == pytest.approx(0.933, rel=1e-3)
    assert rhoA == pytest.approx(0.108, rel=1e-9)
    assert cfg.loop.sample_period == 1e-3


def test_hash_is_stable_and_content_sensitive():
    a = config.validate(default_data())
    b = config.validate(default_data())
    assert a.hash == b.hash
    d = default_data()
    d["beam"]["length"] = 0.6
    assert config.validate(d).hash != a.hash


@pytest.mark.parametrize("mutate, where, phrase", [
    (lambda d: d["beam"].pop("length"), "beam.length", "missing field"),
    (lambda d: d["beam"].update(lenght=0.5), "beam.lenght", "unknown field"),
    (lambda d: d.update(extra={}), "extra", "unknown section"),
    (lambda d: d.pop("motor"), "motor", "missing section"),
    (lambda d: d["beam"].update(length="half a metre"), "beam.length", "expected a number"),
    (lambda d: d["beam"].update(length=float("nan")), "beam.length", "must be finite"),
    (lambda d: d["beam"].update(length=float("inf")), "beam.length", "must be finite"),
    (lambda d: d["beam"].update(length=-0.5), "beam.length", "must be in [0.01, 100]"),
    (lambda d: d["payload"].update(mass=-1.0), "payload.mass", "must be in [0, 1e5]"),
    (lambda d: d["loop"].update(modes=2.5), "loop.modes", "expected an integer"),
    (lambda d: d["loop"].update(modes=7), "loop.modes", "must be in [1, 4]"),
    (lambda d: d["loop"].update(allow_unstable=1), "loop.allow_unstable", "expected true or false"),
    (lambda d: d["loop"].update({"lambda": 1.5}), "loop.lambda", "must be in [0, 1]"),
    (lambda d: d["inverse"].update(contour="talbot"), "inverse.contour", "must be one of"),
    (lambda d: d["task"].update(end_time=1.0), "task.end_time", "after the end of the move"),
    (lambda d: d.update(kind="submarine"), "kind", "unknown kind"),
])
def test_bad_config_names_field_and_problem(mutate, where, phrase):
    d = copy.deepcopy(default_data())
    mutate(d)
    with pytest.raises(config.ConfigError) as info:
        config.validate(d)
    assert info.value.where == where
    assert phrase in info.value.problem


def test_cli_bad_config_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT.read_text().replace("length = 0.5", "length = -0.5"))
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "check", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "beam.length" in lines[0] and "must be in [0.01, 100]" in lines[0]
    assert r.stdout == ""


def test_cli_unreadable_and_not_toml(tmp_path):
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "check", str(tmp_path / "nope.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "cannot read" in r.stderr
    junk = tmp_path / "junk.toml"
    junk.write_text("kind = [unclosed")
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "check", str(junk)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not valid TOML" in r.stderr


def test_every_number_of_every_kind_has_a_finite_range_and_its_reason():
    """No numeric field is unbounded on either side, and each says why its range is what it is
    (config-doc prints it)."""
    missing = []
    for schema in config.SCHEMAS.values():
        for s in schema.sections:
            for f in s.fields:
                if f.type not in ("float", "int", "floats"):
                    continue
                bounds = f.check.bounds() if hasattr(f.check, "bounds") else (None, None, False, False)
                lo, hi = bounds[0], bounds[1]
                if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)) or not f.why:
                    missing.append(f"{schema.kind} {s.name}.{f.name}")
    assert not missing, missing
