"""The serial arm's SIL (flexarm.sil.serial) without a bus: the plant against flexarm.statics,
the checks on runs made here (a clean one passes, each kind of fault is caught), and the
refusals of `flexarm sil` on a dh_arm config. The runs in the VM: test_sil_serial_vm.py."""

import math
import tomllib

import numpy as np
import pytest

from flexarm import cli, config
from flexarm import statics as S
from flexarm.paths import CONFIGS
from flexarm.sil import serial
from flexarm.sil.runner import dump_toml

THREE, FIVE = CONFIGS / "bicchi_3dof.toml", CONFIGS / "bicchi_5dof.toml"
RUNNING, DONE, IDLE, FAULT = (serial._code(n) for n in ("RUNNING", "DONE", "IDLE", "FAULT"))


def test_the_servo_is_the_exact_zero_order_hold_of_a_first_order_lag():
    cfg = config.load(THREE)
    p = serial.SerialPlant(cfg)
    tau, T = serial.settings(cfg)["servo_time_constant"], cfg.schedule.sample_period
    # a step of 1e-3 rad: after k periods the lag is exp(-k T / tau) of it, the continuous answer
    for k in range(1, 6):
        p.follow([1e-3] * 3)
        assert p.q[0] == pytest.approx(1e-3 * (1 - math.exp(-k * T / tau)), rel=1e-12)
    n = serial.settle_steps(cfg)
    assert math.exp(-n * T / tau) <= 1e-12 < math.exp(-(n - 1) * T / tau)


def test_the_plant_is_the_statics_under_the_scheduled_load():
    cfg = config.load(FIVE)
    p = serial.SerialPlant(cfg)
    we, wd = p.load(0.5)
    assert np.allclose(we, [0, 5, 0, 0, 0, 0]) and np.allclose(wd, [0, 5, 0, 0, 0, 25])
    we, wd = p.load(1.1)  # the hold of the paper's case
    assert np.allclose(we, cfg.load.wrench) and np.allclose(wd, cfg.task.wrench)
    c = S.correct_config(cfg)
    assert np.allclose(p.base_wrench(c.q_initial, 1.2), c.initial.wrench[0], rtol=0, atol=1e-12)
    assert np.allclose(p.base_wrench(c.q_final, 1.2), c.final.wrench[0], rtol=0, atol=1e-12)


def _tables(cfg):
    sc = S.dh_joint_corrections(cfg)
    f32 = lambda a: np.asarray(a, dtype=np.float32).astype(float)  # noqa: E731
    return {"joint_setpoint": f32(sc.q_corrected), "joint_nominal": f32(sc.q_nominal)}


def _simulate(cfg, scenario, tables, *, event=None, stuck_from=None, wrong_row=None):
    """What the node would record with a firmware that does what sarm.h says."""
    p = serial.SerialPlant(cfg)
    table = tables["joint_nominal" if scenario == "nominal" else "joint_setpoint"]
    rows = table.shape[0]
    run = serial.SerialRun(scenario, event_step=event)
    held = None
    state = RUNNING
    fault = 0
    for k in range(rows + serial.AFTER_STEPS if event is None else event + serial.AFTER_EVENT_STEPS):
        t = k * p.period
        q_enc = [serial._f32(x) for x in p.q]
        we, _ = p.load(t)
        wb = p.base_wrench(p.q, t)
        hold = 0
        if event is not None and k >= event + (0 if scenario == "stop" else 4):
            state, fault = (IDLE, 0) if scenario == "stop" else (FAULT, 3)
        if state in (IDLE, FAULT):
            q_set, hold = held, 1
        else:
            q_set = list(table[min(k, rows - 1)])
            if wrong_row is not None and k == wrong_row:
                q_set = list(table[min(k + 1, rows - 1)])
            if k >= rows:
                state = DONE
        held = q_set
        run.records.append(
            serial.Record(k, t, q_set, [hold] * p.arm.n, q_enc, [serial._f32(x) for x in we],
                          [serial._f32(x) for x in wb], state, fault)
        )
        if stuck_from is None or k < stuck_from:
            p.follow(q_set)
    return run


@pytest.mark.parametrize("path", [THREE, FIVE])
def test_clean_runs_pass_every_check(path):
    cfg = config.load(path)
    tables = _tables(cfg)
    for scenario, event in (("corrected", None), ("nominal", None), ("stop", 60), ("drop", 60)):
        checks = serial.serial_checks(_simulate(cfg, scenario, tables, event=event), cfg, tables)
        assert checks and all(c["pass"] for c in checks), (scenario, [c for c in checks if not c["pass"]])
    names = [c["name"] for c in serial.serial_checks(_simulate(cfg, "nominal", tables), cfg, tables)]
    assert any("paper" in n for n in names)


def test_the_checks_catch_what_they_are_for():
    cfg = config.load(THREE)
    tables = _tables(cfg)

    def failed(run):
        return {c["name"].split(":")[0] for c in serial.serial_checks(run, cfg, tables) if not c["pass"]}

    # a row sent one step early
    assert any("stored table row" in n for n in failed(_simulate(cfg, "corrected", tables, wrong_row=40)))
    # servos that stop following before the hold: the reported wrench is off
    assert any("settled samples" in n for n in failed(_simulate(cfg, "corrected", tables, stuck_from=100)))
    # the nominal stream judged as the corrected one: the uncorrected error is the paper's 1.16 N
    wrong = _simulate(cfg, "nominal", tables)
    wrong.scenario = "corrected"
    assert any("every sample" in n for n in failed(wrong))
    # a stop that moves a joint
    run = _simulate(cfg, "stop", tables, event=60)
    run.records[70].q_set = [q + 1e-9 for q in run.records[70].q_set]
    assert any("after the stop" in n for n in failed(run))
    # a hand-shake that failed
    assert failed(serial.SerialRun("corrected", error="boot: no STATUS")) == {"hand-shake and run"}


def _write(tmp_path, data):
    path = tmp_path / "arm.toml"
    path.write_text(dump_toml(config.validate(data).to_dict()))
    return path


def _sil(capsys, *args):
    code = cli.main(["sil", *map(str, args)])
    return code, capsys.readouterr().err


def test_sil_refuses_what_the_serial_arm_cannot_run(capsys, tmp_path):
    data = tomllib.loads(THREE.read_text())
    del data["schedule"], data["waypoint"]
    code, err = _sil(capsys, _write(tmp_path, data), "--out", tmp_path / "o")
    assert code == 2 and "no [schedule]" in err and len(err.strip().splitlines()) == 1
    code, err = _sil(capsys, THREE, "--mode", "ff", "--out", tmp_path / "o")
    assert code == 2 and "serial arm" in err
    code, err = _sil(capsys, THREE, "--scenarios", "both", "--out", tmp_path / "o")
    assert code == 2 and "unknown serial-arm scenario 'both'" in err
    code, err = _sil(capsys, CONFIGS / "deluca_uniform.toml", "--out", tmp_path / "o")
    assert code == 2 and "spring_link" in err
    assert not (tmp_path / "o").exists()
