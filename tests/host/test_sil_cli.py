"""`flexarm sil` refuses bad requests with one line and the right exit status, before any run."""

import json
import subprocess
import sys

import pytest
from flexarm import paths

ROOT = paths.ROOT
FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")


def sil(*args, tmp):
    return subprocess.run([*FLEXARM, "sil", *args, "--out", str(tmp / "out")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args, code, phrase", [
    (["--scenarios", "both,warp"], 2, "unknown run 'warp'"),
    (["--scenarios", "all", "--mode", "ff"], 2, "--scenarios fixes mode"),
    (["--scenarios", "ff@rust"], 2, "the plant node after @ is one of"),
    (["--scenarios", "warp@python"], 2, "unknown run 'warp@python'"),
    (["--plant-node", "rust"], 2, "invalid choice"),
    (["--lambda", "1.5"], 2, "--lambda: must be in [0, 1]"),
    (["--duration", "0"], 2, "--duration: must be > 0"),
    (["--firmware", "/nonexistent/flexarm-linux"], 2, "--firmware: no such file"),
    (["--bus", "nocan7"], 1, "--bus nocan7: no such CAN interface"),
    (["--lockstep", "--realtime"], 2, "not allowed with argument"),
])
def test_bad_requests_fail_fast_with_one_line(args, code, phrase, tmp_path):
    res = sil(*args, tmp=tmp_path)
    assert res.returncode == code, res.stderr
    assert phrase in res.stderr
    assert not (tmp_path / "out" / "report.json").exists()


def test_bad_config_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (ROOT / "host" / "configs" / "default.toml").read_text().replace('timing = "lockstep"', 'timing = "sometimes"')
    bad.write_text(text)
    res = subprocess.run([*FLEXARM, "sil", str(bad), "--out", str(tmp_path / "o")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "sil.timing" in res.stderr


def test_scenario_names_pick_the_plant_node(tmp_path):
    from flexarm import config
    from flexarm.sil import runner
    cfg = config.load(ROOT / "host" / "configs" / "default.toml")
    plan = {"scenarios": ["ff", "ff@python", "garbage@c", "realtime"], "plant_node": "auto"}
    runs = runner._scenario_list(plan, cfg)
    assert [(sc.name, node) for sc, node in runs] == [("ff", "auto"), ("ff@python", "python"),
                                                      ("garbage@c", "c"), ("realtime", "auto")]
    assert runner.plant_node_command("python", runs[0][0], in_vm=True) is None
    # garbage and real time stay on the Python node whatever was asked for
    assert runner.plant_node_command("c", runs[2][0], in_vm=True) is None
    assert runner.plant_node_command("c", runs[3][0], in_vm=True) is None


@pytest.mark.parametrize("text, phrase", [
    ('[truth]\n"task.stroke" = 0.2\n', "truth.task.stroke: not a physical field"),
    ('[truth]\n"payload.mass" = -1.0\n', "truth.payload.mass: must be in [0, "),
    ('[truth]\n"payload.mas" = 0.1\n', "truth.payload.mas: unknown field"),
    ('[truth]\n"drive.backlash" = 1e-4\n', "truth: drive.compliance: missing field"),
    ('[beam]\nlength = 0.6\n', "a truth file holds one [truth] table"),
])
def test_bad_truth_file_is_one_line_exit_2_nothing_written(text, phrase, tmp_path):
    truth = tmp_path / "truth.toml"
    truth.write_text(text)
    res = sil("--truth", str(truth), tmp=tmp_path)
    assert res.returncode == 2, res.stderr
    assert phrase in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_plan_carries_the_truth_and_the_run_plants_it(tmp_path):
    """The config's own [truth] and the --truth file's (which wins) go to the plan; each run's
    plant is the design with them applied, its tables and checks the design's."""
    from flexarm import config
    from flexarm.sil import runner
    cfg_path = tmp_path / "cfg.toml"
    cfg_path.write_text((ROOT / "host" / "configs" / "default.toml").read_text()
                        + '\n[truth]\n"payload.mass" = 0.07\n"motor.torque_constant" = 0.046\n')
    cfg = config.load(cfg_path)
    arm = config.truth_config(cfg, {"payload.mass": 0.065, "rig.coulomb_friction": 0.2})
    plan = runner.prepare(cfg_path, ["both"], tmp_path / "out", truth=dict(arm.overrides))
    truth = json.loads(plan.read_text())["truth"]
    assert truth == {"motor.torque_constant": 0.046, "payload.mass": 0.065, "rig.coulomb_friction": 0.2}
    plant = runner.scenario_plant(config.load(json.loads(plan.read_text())["config"]), truth, 0.15)
    assert plant.cfg.payload.mass == 0.065 and plant.effects.coulomb == 0.2
    assert plant.modes_hz(1)[0] < runner.scenario_plant(config.load(ROOT / "host" / "configs" / "default.toml"),
                                                        None, 0.15).modes_hz(1)[0]   # a heavier payload
