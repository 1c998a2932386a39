"""The mismatch scenario without a bus: its truth arm, its place before the run it is judged
against, and its checks on a run of the firmware's Python double (tests/host/sil_standin.py)
judged against feed-forward results made better and worse than it. The run on vcan with the real
firmware is in test_sil_scenarios.py (one VM boot)."""

import itertools

import numpy as np
import pytest

from flexarm import config, paths
from flexarm.sil import checks, harness
from flexarm.sil.arm import SilArm

DURATION = 1.2  # s of the task: the move is under way
_bus_names = itertools.count()


@pytest.fixture(scope="module")
def cfg():
    return config.load(paths.DEFAULT_CONFIG)


def test_the_mismatch_arm_is_the_design_with_four_fields_changed(cfg):
    sc = harness.scenarios(cfg)
    truth = dict(sc["mismatch"].truth)
    assert truth == dict(sc["mismatch-ff"].truth)
    assert truth["payload.mass"] == pytest.approx(1.2 * cfg.payload.mass, rel=1e-15)
    assert truth["motor.torque_constant"] == pytest.approx(0.92 * cfg.motor.torque_constant, rel=1e-15)
    assert truth["rig.coulomb_friction"] == 0.2 and truth["rig.latency_steps"] == 1
    arm = config.truth_config(cfg, truth)  # a valid arm, and the plant the scenario runs
    assert dict(arm.overrides) == truth and arm.hash != cfg.hash
    assert sc["mismatch"].mode == cfg.sil.mode and sc["mismatch-ff"].mode == "ff"
    names = list(sc)
    assert names.index("mismatch-ff") < names.index("mismatch")  # `all` runs the comparison first


@pytest.fixture(scope="module")
def judged(standin, cfg, tmp_path_factory):
    sc = harness.scenarios(cfg)["mismatch"]
    plant = SilArm(config.truth_config(cfg, dict(sc.truth)))
    fw = standin(cfg, plant.encoder_m_per_count, cfg.hash)
    out = tmp_path_factory.mktemp("mismatch")
    run = harness.run_scenario(sc, cfg, fw, f"virtual:m{next(_bus_names)}", plant, out / "m", duration=DURATION)
    sig = checks.signals(run, cfg, np.zeros((harness.task_steps(cfg) + 1, 3)))
    ctx = {"bus": "virtual", "vm": False, "lambda": 0.15, "lambda0": 0.0}
    n = harness.task_steps(cfg, DURATION)

    rms = checks.evaluate(run, cfg, sig, ctx, None, n_steps=n)["rms_tip_error_m"]

    def judge(ff, bound_factor=2.0):
        """The run judged with the bound at bound_factor x its RMS (the double is not the
        firmware: only the checks' logic is under test here)."""
        d = cfg.to_dict()
        d["sil"]["tip_rms_bound"] = bound_factor * rms / abs(cfg.task.stroke)
        return checks.evaluate(run, config.validate(d), sig, ctx, ff, n_steps=n)

    return judge, rms


def _failed(r):
    return [c["name"] for c in r["checks"] if not c["pass"]]


def test_mismatch_passes_when_it_beats_feedforward(judged):
    judge, rms = judged
    assert rms > 0
    assert _failed(judge({"rms_tip_error_m": 2 * rms, "fault": None})) == []
    assert _failed(judge({"rms_tip_error_m": 0.5 * rms, "fault": "DIVERGENCE"})) == []  # ff faulted


def test_mismatch_fails_when_feedforward_does_better(judged):
    judge, rms = judged
    assert _failed(judge({"rms_tip_error_m": 0.5 * rms, "fault": None})) == [
        "RMS tip error below feed-forward's on the same arm (m)"
    ]


def test_mismatch_fails_beyond_the_bound(judged):
    judge, rms = judged
    assert _failed(judge({"rms_tip_error_m": 2 * rms, "fault": None}, bound_factor=0.5)) == ["RMS tip error (m)"]


def test_mismatch_without_its_feedforward_run_fails(judged):
    judge, _ = judged
    assert _failed(judge(None)) == ["feed-forward run on the same arm for comparison"]
