"""`flexarm correct`: JSON keys and values, --at-deg, the human summary, exit codes 2 and 3."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from flexarm import cli
from flexarm import paths
from flexarm.sil.runner import dump_toml

ROOT = paths.ROOT
CONFIGS = ROOT / "host" / "configs"
KEYS = ("tip_pose_initial", "tip_pose_final", "q_setpoint_deg_final", "wrench_base_initial",
        "wrench_error_initial", "wrench_error_final", "V_final", "iterations", "method",
        "equivalent_joint_rotation_deg_initial", "equivalent_joint_rotation_deg_final")


def run(capsys, *argv):
    code = cli.main(["correct", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("n", [3, 5])
def test_json_has_the_keys_and_solves_the_task(capsys, n):
    code, out, err = run(capsys, CONFIGS / f"bicchi_{n}dof.toml", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert set(KEYS) <= set(d)
    assert d["method"] == "default" and d["iterations"] <= 20 and d["V_final"] < 1e-6
    T = np.array(d["tip_pose_final"])
    assert T.shape == (4, 4) and round(T[0, 3], 4) == n
    assert np.allclose(np.round(T[:3, :3], 4), np.eye(3))
    assert len(d["wrench_base_initial"]) == 6 and len(d["q_setpoint_deg_final"]) == n
    assert d["family_dimension"] == n - 2
    assert f"{n - 2}-parameter family" in d["note"] and "minimum-norm" in d["note"]
    # the initial wrench error is the paper's Table 1.a / 2.a (to about a unit of the 4th digit)
    paper = {3: [1.1561, 0.0670, 0.0251], 5: [2.9975, 0.4598, 0.3657]}[n]
    assert np.allclose(np.array(d["wrench_error_initial"])[[0, 1, 5]], paper, atol=2e-4)


@pytest.mark.parametrize("n, q", [(3, "-1.9043,-2.4893,-2.2469"),
                                  (5, "-2.7892,-5.4324,-4.5501,-2.9964,-1.7230")])
def test_at_deg_evaluates_the_papers_final_setpoints(capsys, n, q):
    code, out, err = run(capsys, CONFIGS / f"bicchi_{n}dof.toml", "--json", f"--at-deg={q}")
    assert code == 0, err
    d = json.loads(out)
    assert d["iterations"] == 0 and d["method"] == "at"
    assert np.allclose(d["q_setpoint_deg_final"], [float(x) for x in q.split(",")])
    assert np.abs(d["wrench_error_final"]).max() < 2e-4
    assert d["tip_pose_final"] == d["tip_pose_initial"]


def test_bicchi_method_from_the_cli(capsys):
    code, out, err = run(capsys, CONFIGS / "bicchi_3dof.toml", "--json", "--method", "bicchi")
    assert code == 0, err
    d = json.loads(out)
    assert d["method"] == "bicchi" and d["V_final"] < 1e-6 and d["iterations"] >= 1


def test_human_summary(capsys):
    code, out, _ = run(capsys, CONFIGS / "bicchi_3dof.toml")
    assert code == 0
    assert "final:" in out and "wrench error" in out and "1-parameter family" in out
    assert "3.0000" in out


@pytest.mark.parametrize("value, phrase", [("1,2", "expected 3"), ("1,x,2", "not a list of numbers"),
                                           ("1,nan,2", "finite")])
def test_bad_at_deg_is_one_line_exit_2(capsys, value, phrase):
    code, out, err = run(capsys, CONFIGS / "bicchi_3dof.toml", f"--at-deg={value}")
    assert code == cli.EXIT_USAGE
    assert out == "" and len(err.strip().splitlines()) == 1 and phrase in err


def test_stuck_case_exits_3(capsys, tmp_path):
    text = (CONFIGS / "bicchi_3dof.toml").read_text()
    text = text.replace("wrench = [0.0, 10.0, 0.0, 0.0, 0.0, 30.0]", "wrench = [0.0, 10.0, 1.0, 0.0, 0.0, 30.0]")
    p = tmp_path / "stuck.toml"
    p.write_text(text)
    for method in ("default", "bicchi"):
        code, out, err = run(capsys, p, "--json", "--method", method)
        assert code == cli.EXIT_STUCK == 3
        assert out == "" and "stuck" in err and len(err.strip().splitlines()) == 1


def test_wrong_wrench_length_is_a_config_error(capsys, tmp_path):
    text = (CONFIGS / "bicchi_3dof.toml").read_text()
    p = tmp_path / "bad.toml"
    p.write_text(text.replace("wrench = [0.0, 10.0, 0.0, 0.0, 0.0, 0.0]", "wrench = [0.0, 10.0]"))
    code, out, err = run(capsys, p)
    assert code == 2 and "load.wrench" in err and out == ""


def test_rack_arm_prints_the_correction_table(capsys):
    code, out, err = run(capsys, CONFIGS / "default.toml", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["samples"] == len(d["t_s"]) == len(d["dx_b_m"])
    assert d["dx_b_final_m"] == pytest.approx(d["dx_b_closed_form_final_m"], rel=1e-9)


def test_entry_point_runs_as_a_process():
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "correct", str(CONFIGS / "bicchi_5dof.toml"),
                        "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["tip_pose_final"][0][3] == pytest.approx(5.0, abs=5e-5)


def test_schedule_table(capsys):
    code, out, err = run(capsys, CONFIGS / "bicchi_5dof.toml", "--schedule", "--json")
    assert code == 0, err
    d = json.loads(out)
    q = np.array(d["q_corrected"])
    assert q.shape == (len(d["t_s"]), 5) and np.allclose(q[0], 0.0)
    assert max(d["V"]) < 1e-6
    code, out, err = run(capsys, CONFIGS / "deluca_uniform.toml", "--schedule")
    assert code == 2 and "rack_arm" in err


def test_schedule_needs_a_schedule(capsys, tmp_path):
    import tomllib

    from flexarm import config
    from flexarm.sil.runner import dump_toml

    data = tomllib.loads((CONFIGS / "bicchi_3dof.toml").read_text())
    del data["schedule"], data["waypoint"]
    path = tmp_path / "no_schedule.toml"
    path.write_text(dump_toml(config.validate(data).to_dict()))
    code, out, err = run(capsys, path, "--schedule")
    assert code == 2 and "no [schedule]" in err


@pytest.mark.parametrize(
    "change, where, new",
    [
        (("solver", "seed_tolerance", 1e-6), "solver.seed_tolerance", "solver.bicchi_tolerance"),
        (("solver", "seed_max_iterations", 1000), "solver.seed_max_iterations", "solver.bicchi_max_iterations"),
        (("solver", "seed_max_step", 0.01), "solver.seed_max_step", "solver.bicchi_max_step"),
        (("solver", "method", "seed"), "solver.method", "'bicchi'"),
    ],
)
def test_the_old_names_of_bicchis_method_are_one_line_naming_the_new_one(change, where, new, tmp_path, capsys):
    """Bicchi & Melchiorri's method was "seed": a config that still says so is refused, exit 2,
    one line naming the new name (never silently ignored)."""
    data = tomllib.loads((CONFIGS / "bicchi_3dof.toml").read_text())
    sec, key, value = change
    data[sec][key] = value
    path = tmp_path / "old.toml"
    path.write_text(dump_toml(data))
    code, out, err = run(capsys, path, "--json")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and not out, err
    assert f"{where}:" in lines[0] and new in lines[0], err


def test_method_seed_on_the_command_line_names_bicchi(capsys):
    code, out, err = run(capsys, CONFIGS / "bicchi_3dof.toml", "--json", "--method", "seed")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and not out, err
    assert "--method bicchi" in lines[0]
    code, _, err = run(capsys, CONFIGS / "bicchi_3dof.toml", "--method", "newton")
    assert code == 2 and "one of default, bicchi" in err
