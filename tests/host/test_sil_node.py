"""Plant node and harness logic on python-can's in-process virtual bus, against a Python
TEST DOUBLE of the firmware (tests/host/sil_standin.py), so they run where the kernel has no
CAN. The real firmware on vcan is tested in test_sil_scenarios.py (one VM boot)."""

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexarm import config
from flexarm.sil import checks, harness
from flexarm.sil.arm import SilArm
from flexarm.sil.plant_node import Faults
from flexarm import paths

DEFAULT = paths.ROOT / "host" / "configs" / "default.toml"
DURATION = 1.2                       # s of the task: the move is under way, the stop at 1.0 s happens
_bus_names = itertools.count()


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


def run(standin, cfg, sc, tmp_path, duration=DURATION, **double):
    plant = SilArm(cfg)
    fw = standin(cfg, plant.encoder_m_per_count, cfg.hash, **double)
    r = harness.run_scenario(sc, cfg, fw, f"virtual:t{next(_bus_names)}", plant, tmp_path / sc.name,
                             duration=duration)
    return r, fw


@pytest.fixture(scope="module")
def clean(standin, cfg, tmp_path_factory):
    return run(standin, cfg, harness.scenarios(cfg)["both"], tmp_path_factory.mktemp("clean"))


def test_lockstep_clean_run_is_complete(cfg, clean):
    r, fw = clean
    n = harness.task_steps(cfg, DURATION)
    assert r.error is None and r.fault is None
    assert [x.k for x in r.records] == list(range(n))
    c = r.node.counters
    assert c.commands_missing == c.commands_lost == c.status_missing == 0
    # the plant got what the firmware sent, step by step (decoded at the DBC's 1 mV)
    volts = np.array([x.volts for x in r.records])
    assert np.all(volts == np.array([x.command["armature_voltage"] for x in r.records]))
    assert np.max(np.abs(volts)) > 0.1                      # the move really drove the motor
    tip = np.array([x.truth["tip"] for x in r.records])
    assert tip[-1] > 0.02                                   # and the arm moved
    assert (r.final_state, r.firmware_rc) == ("IDLE", 0)    # stopped by the harness's STOP


def test_frames_log_is_candump_format(clean, tmp_path_factory):
    r, _ = clean
    # the log of the clean run: every line "(sec) iface ID#DATA"
    log = next(Path(tmp_path_factory.getbasetemp()).glob("clean*/both/frames.log")).read_text().splitlines()
    assert len(log) > 3 * len(r.records)                    # SENSORS, SYNC, COMMAND, STATUS per step
    for line in log[:50]:
        ts, iface, frame = line.split()[:3]
        assert ts.startswith("(") and ts.endswith(")") and "#" in frame


def test_garbage_is_rejected_counted_and_changes_nothing(standin, cfg, clean, tmp_path):
    sc = harness.scenarios(cfg)["garbage"]
    r, fw = run(standin, cfg, sc, tmp_path)
    cnt = checks.counters(r)
    assert cnt["garbage_injected"] > 100
    assert cnt["rejected_by_plant_node"] == cnt["garbage_injected"]
    fwr = cnt["rejected_by_firmware"]
    assert fwr["rejected_dlc"] + fwr["rejected_id"] == cnt["garbage_injected"]
    assert fwr["rejected_dlc"] > 0 and fwr["rejected_id"] > 0
    same = np.array([x.volts for x in r.records]) == np.array([x.volts for x in clean[0].records])
    assert same.all()


def test_plant_stop_ends_in_sensor_timeout_and_zero_volts(standin, cfg, tmp_path):
    sc = harness.scenarios(cfg)["stop"]
    r, _ = run(standin, cfg, sc, tmp_path)
    stop = sc.faults.stop_at_step
    assert r.fault == "SENSOR_TIMEOUT"
    assert stop < r.fault_step <= stop + 5                  # the double's timeout: 5 steps
    ok, worst = checks.zero_after_fault(r, 1)
    assert ok and worst == 0.0
    # no sensor frame went out after the stop, and the plant did not move
    assert not any(x.sent for x in r.records if x.k >= stop)
    tips = {x.truth["tip"] for x in r.records if x.k >= stop + 1}
    assert len(tips) == 1


def test_syncs_stopped_mid_run_end_in_the_watchdog_fault_and_zero_volts(standin, cfg, tmp_path):
    sc = harness.scenarios(cfg)["nosync"]
    r, _ = run(standin, cfg, sc, tmp_path, watchdog_s=harness.SYNC_WATCHDOG_S)
    stop = sc.faults.sync_stop_at_step
    assert r.fault == "WATCHDOG" and r.fault_step == stop
    assert max(abs(x.volts) for x in r.records if x.k < stop) > 0.01
    assert all(x.volts == 0.0 for x in r.records if x.k >= stop)
    judged = checks._nosync_checks(r, sc)
    assert all(c.passed for c in judged), [(c.name, c.value, c.bound) for c in judged]
    assert harness.SYNC_WATCHDOG_S <= r.node.counters.sync_silence_s


def test_dropped_sensor_frames_follow_the_seeded_mask(standin, cfg, tmp_path):
    sc = replace(harness.scenarios(cfg)["drop"], faults=Faults(drop_sensor_fraction=0.05, seed=3))
    r, _ = run(standin, cfg, sc, tmp_path)
    n = harness.task_steps(cfg, DURATION)
    mask = np.random.default_rng(3).random(n) < 0.05
    assert [x.k for x in r.records if not x.sent] == [k for k in range(1, n) if mask[k]]
    assert r.node.counters.sensors_dropped == mask[1:].sum()


def test_checks_fail_when_the_bound_is_broken(cfg, clean):
    """The tip check is a real bound: the same run judged against a tighter bound fails."""
    r, _ = clean
    sig = checks.signals(r, cfg, np.zeros((harness.task_steps(cfg) + 1, 3)))
    ctx = {"bus": "virtual", "vm": False, "lambda": 0.3, "lambda0": 0.0}
    n = harness.task_steps(cfg, DURATION)
    rms = checks.evaluate(r, cfg, sig, ctx, n_steps=n)["rms_tip_error_m"]
    judged = {}
    for factor in (2.0, 0.5):
        d = cfg.to_dict()
        d["sil"]["tip_rms_bound"] = factor * rms / abs(cfg.task.stroke)
        judged[factor] = checks.evaluate(r, config.validate(d), sig, ctx, n_steps=n)
    assert checks.passed(judged[2.0])
    assert [c["name"] for c in judged[0.5]["checks"] if not c["pass"]] == ["RMS tip error (m)"]


def test_diagnosis_names_the_frequency_of_the_volts_before_a_fault(cfg, clean):
    """A synthetic run: 31 Hz in the command before the fault is reported as 31 Hz."""
    r, _ = clean
    T = cfg.loop.sample_period
    fake = replace(r, fault_step=400, fault="SENSOR_RANGE")
    sig = checks.signals(fake, cfg, np.zeros((harness.task_steps(cfg) + 1, 3)))
    t = sig["t"]
    sig.columns["volts"] = 0.3 + np.sin(2 * np.pi * 31.0 * t) * np.exp(3 * t)
    d = checks.diagnosis(fake, sig, T, [3.2, 30.4])
    assert abs(d["oscillation_hz"] - 31.0) <= 1 / 0.3        # the window's frequency resolution
    assert checks.diagnosis(r, sig, T)["oscillation_hz"] is None    # no fault, no diagnosis


class DeadFirmware:
    """A firmware whose process is gone at once (crash at start-up)."""

    def start(self, iface, timing, log_path):
        return self

    def alive(self):
        return False

    def stop(self):
        return 1


def test_a_dead_firmware_fails_the_run_at_once(cfg, tmp_path):
    r = harness.run_scenario(harness.scenarios(cfg)["both"], cfg, DeadFirmware(), f"virtual:t{next(_bus_names)}",
                             SilArm(cfg), tmp_path / "dead", duration=0.1)
    assert "has ended" in r.error and r.records == []


def test_a_firmware_that_stops_answering_ends_the_run(standin, cfg, tmp_path):
    d = cfg.to_dict()
    d["sil"]["command_timeout"] = 0.02
    cfg2 = config.validate(d)
    plant = SilArm(cfg2)
    fw = standin(cfg2, plant.encoder_m_per_count, cfg2.hash, mute_after=50)
    r = harness.run_scenario(harness.scenarios(cfg2)["both"], cfg2, fw, f"virtual:t{next(_bus_names)}", plant,
                             tmp_path / "mute", duration=1.0)
    assert r.error is not None and "stopped answering" in r.error
    assert len(r.records) <= 50 + harness.SILENT_STEPS_MAX + 2


def test_realtime_sensors_frames_leave_late_by_the_seeded_jitter(cfg, monkeypatch):
    """[rig] jitter: in a real-time run each SENSORS frame waits the plant's next seeded delay
    after its reading (and nothing else changes): the wait right after each reading is it."""
    from flexarm.sil import plant_node as pn
    from flexarm.sil.codec import Codec
    from flexarm.sil.bus import open_bus

    d = cfg.to_dict()
    d["rig"] = {"jitter": 3e-4}
    arm = SilArm(config.validate(d))
    twin = SilArm(config.validate(d))
    expected = [twin.frame_delay() for _ in range(30)]
    events = []
    read = arm.sensors
    monkeypatch.setattr(arm, "sensors", lambda: (events.append("read"), read())[1])
    monkeypatch.setattr(pn.time, "sleep", lambda s: events.append(s))
    iface = f"virtual:jitter{next(_bus_names)}"
    node = pn.PlantNode(open_bus(iface), arm, Codec(arm.strain_per_unit), cfg.loop.sample_period, arm.lam)
    try:
        node.realtime(30, lambda rec: False)
    finally:
        node.close()
    after_read = [events[i + 1] for i, e in enumerate(events) if e == "read"]
    assert after_read == expected
    assert all(0 <= x < 3e-4 for x in expected) and len(set(expected)) == 30
