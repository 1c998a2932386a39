"""Every command of the CLI with a config of every kind: a command given a kind it does not
handle answers in one line with exit 2, never a traceback; the kinds it handles are run here
where that is quick (the slow runs have their own tests: test_invert, test_simulate_cli,
test_lambda_cli, test_tables, test_sil_*)."""

import tomllib

import pytest

from flexarm import cli, config
from flexarm.paths import CONFIGS
from flexarm.sil.runner import dump_toml

KINDS = {
    "rack_arm": CONFIGS / "default.toml",
    "spring_link": CONFIGS / "deluca_uniform.toml",
    "dh_arm": CONFIGS / "bicchi_3dof.toml",
    "dh_arm without schedule": None,  # written by the test
    "dh_arm with 9 joints": None,
}
# command -> the kinds it handles (config-doc takes no config)
HANDLES = {
    "invert": {"rack_arm"},
    "correct": {"rack_arm", "dh_arm", "dh_arm without schedule", "dh_arm with 9 joints"},
    "lambda": {"rack_arm", "spring_link"},
    "simulate": {"rack_arm", "spring_link"},
    "tables": {"rack_arm", "dh_arm"},
    "sil": {"rack_arm", "dh_arm"},
    "robust": {"rack_arm"},
    "check": set(KINDS),
    "identify": {"rack_arm"},  # the config is --config; its log is checked after the kind
}
# handled and quick: run here to the end (exit 0)
QUICK = {("check", k) for k in KINDS} | {
    ("correct", "dh_arm"),
    ("correct", "dh_arm without schedule"),
    ("correct", "dh_arm with 9 joints"),
    ("correct", "rack_arm"),
    ("tables", "dh_arm"),
}


def test_the_table_names_every_command():
    assert set(HANDLES) | {"config-doc"} == {c.rstrip("_").replace("_", "-") for c in cli.COMMANDS}


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    d = tmp_path_factory.mktemp("kinds")
    out = dict(KINDS)
    data = tomllib.loads(KINDS["dh_arm"].read_text())
    del data["schedule"], data["waypoint"]
    out["dh_arm without schedule"] = d / "no_schedule.toml"
    out["dh_arm without schedule"].write_text(dump_toml(config.validate(data).to_dict()))
    data = tomllib.loads(KINDS["dh_arm"].read_text())
    data["joint"] = [dict(data["joint"][0]) for _ in range(9)]
    for w in data["waypoint"]:
        w["setpoint"] = [0.0] * 9
    data["task"]["wrench"] = [0.0, 10.0, 0.0, 0.0, 0.0, 90.0]
    out["dh_arm with 9 joints"] = d / "nine.toml"
    out["dh_arm with 9 joints"].write_text(dump_toml(config.validate(data).to_dict()))
    return out


CASES = [(c, k) for c in HANDLES for k in KINDS if k not in HANDLES[c] or (c, k) in QUICK]
# handled but refused before any work: the schedule and the joint count the firmware needs
CASES += [("tables", "dh_arm without schedule"), ("tables", "dh_arm with 9 joints")]
CASES += [("sil", "dh_arm without schedule"), ("sil", "dh_arm with 9 joints")]


@pytest.mark.parametrize("command, kind", CASES)
def test_no_traceback_on_any_kind(command, kind, paths, capsys, tmp_path):
    out = tmp_path / "out"
    args = [command, str(paths[kind])]
    if command == "identify":
        log = tmp_path / "frames.log"
        log.write_text("")
        args = [command, str(log), "--config", str(paths[kind]), "--out", str(out / "identified.toml")]
    if command in ("invert", "simulate", "tables", "sil", "lambda", "robust"):
        args += ["--out", str(out)]
    if command == "tables":
        args += ["--numeric-env", "native"]
    code = cli.main(args)
    stdout, err = capsys.readouterr()
    assert "Traceback" not in stdout + err
    if (command, kind) in QUICK:
        assert code == 0, err
    else:
        assert code == 2, (code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("flexarm: "), err
        assert not out.exists()
        if command == "identify":  # refused for its kind, before the (empty) log is read
            assert kind in err or paths[kind].name in err, err
