"""The C plant node (firmware/sil/plant_node.c) against the Python reference, without a bus:
the same plan, the same volts, the same readings and outputs as SilArm step by step. (Its
lockstep run on vcan is in test_sil_scenarios.py, one VM boot.)"""

import subprocess

import numpy as np
import pytest

from flexarm import config
from flexarm.sil import fast_node
from flexarm.sil.arm import SilArm
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"


@pytest.fixture(scope="module")
def exe(build_firmware):
    build_firmware("plant-node")
    return fast_node.EXECUTABLE


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


def test_noise_drawn_at_once_is_the_noise_drawn_reading_by_reading(cfg):
    a, b = SilArm(cfg), SilArm(cfg)
    at_once = b.stepper.rng.standard_normal((50, 3))
    one_by_one = np.array([a.stepper.rng.standard_normal(3) for _ in range(50)])
    assert np.array_equal(at_once, one_by_one)


def python_run(plant, volts, stuck=None):
    rows = []
    for v in volts:
        r = plant.sensors()
        plant.step(v)
        rows.append([r["encoder_counts"], r["root_strain"], r["tip_force"], r["tip_moment"], *plant.y])
        if stuck is not None:  # what the step ended in: stuck, at the current limit, in the dead band
            st = plant.stepper
            stuck.append((st.stuck, st.last_mode.current, st.last_mode.gap))
    return np.array(rows)


# Every effect alone and all together (the volts below cross zero speed, reverse through the
# dead band and pass the supply).
EFFECTS = {
    "none": {},
    "friction": {"rig.coulomb_friction": 1.0, "rig.static_friction_ratio": 1.4},
    "compliance": {"drive.compliance": 2e-5, "drive.damping": 5.0},
    "backlash": {"drive.compliance": 2e-5, "drive.damping": 5.0, "drive.backlash": 2e-4},
    "sensor errors": {
        "rig.encoder_scale_error": 0.01,
        "rig.strain_gain_error": -0.05,
        "rig.strain_offset": 2e-6,
        "rig.force_offset": 0.02,
        "rig.moment_offset": -1e-3,
    },
    "latency": {"rig.latency_steps": 3},
    "current limit": {"rig.current_limited": True, "motor.current_limit": 2.0},
    "current limit, L > 0": {"rig.current_limited": True, "motor.current_limit": 2.0, "motor.inductance": 2e-3},
}
EFFECTS["all"] = {k: v for case in EFFECTS.values() for k, v in case.items() if k != "motor.inductance"}


def with_fields(cfg, fields):
    d = cfg.to_dict()
    for name, value in fields.items():
        sec, _, f = name.partition(".")
        d.setdefault(sec, {})[f] = value
    return config.validate(d)


def rounding_envelope(cfg, volts, reference):
    """What two correct evaluations of the same plant in double precision may differ by, per
    column of python_run, relative to the column's scale. Each (sub-)step's Ad x + Bd w is within
    gamma (|Ad||x| + |Bd||w|) of exact in any summation order (gamma = m u/(1 - m u), m = n + 5
    terms, u the unit round-off), so C and Python are within 2 gamma of each other: the same
    plant is run again with a perturbation of that size (random signs) in every sub-step, and
    the outputs' evaluation adds its own 2 gamma (|C||x| + |Ds||w|)."""
    arm = SilArm(cfg)
    for _ in range(7):
        arm.sensors()
    st = arm.stepper
    u = np.finfo(float).eps / 2
    gamma = 2 * (st.n + 5) * u / (1 - (st.n + 5) * u)
    rng = np.random.default_rng(11)
    mags = []

    def perturbed(mode, x, w):
        exact = mode.Ad @ x + mode.Bd @ w
        size = np.abs(mode.Ad) @ np.abs(x) + np.abs(mode.Bd) @ np.abs(w)
        return exact + gamma * size * rng.uniform(-1.0, 1.0, x.shape)

    st._advance = perturbed
    rows = []
    for v in volts:
        r = arm.sensors()
        arm.step(v)
        rows.append([r["encoder_counts"], r["root_strain"], r["tip_force"], r["tip_moment"], *arm.y])
        mags.append(np.abs(st._C) @ np.abs(st.x) + np.abs(st.last_mode.Ds) @ np.abs(st.w))
    scale = np.max(np.abs(reference), axis=0)
    out = np.max(np.abs(np.array(rows) - reference), axis=0) / scale
    y_eval = 2 * gamma * np.max(np.array(mags), axis=0) / scale[4:]
    out[4:] += y_eval
    # a reading is the outputs of the step before (strain, wrist force and moment: columns 3-5)
    out[1:4] += y_eval[3:6] * scale[7:10] / scale[1:4]
    return out


@pytest.mark.parametrize("effect", list(EFFECTS))
def test_c_stepper_gives_silarm_readings_and_outputs(cfg, exe, tmp_path, effect):
    cfg = with_fields(cfg, EFFECTS[effect])
    n = 3000
    t = np.arange(n) * cfg.loop.sample_period
    # a move and back, a stretch beyond the supply (the clip), and a few volts of noise
    volts = 3.0 * np.sin(2 * np.pi * 1.3 * t) * (t < 2.0) + np.where((t > 2.2) & (t < 2.3), 40.0, 0.0)
    volts += np.random.default_rng(5).normal(0, 0.5, n)
    ref_plant = SilArm(cfg)
    for _ in range(7):  # a plant that has been read before (a hand-shake)
        ref_plant.sensors()
    c_plant = SilArm(cfg)
    for _ in range(7):
        c_plant.sensors()
    c = fast_node.run_stepper(c_plant, volts, tmp_path, exe)
    stuck: list = []
    ref = python_run(ref_plant, volts, stuck)
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(scale[4:] > 0)
    rel = np.max(np.abs(c - ref), axis=0) / scale
    bound = rounding_envelope(cfg, volts, ref)
    assert np.all(rel[1:] <= bound[1:]), (rel, bound)
    # encoder counts exactly, but rint(motor / count) of two travels that differ by dy can differ
    # where it lies within dy / count of a half count; each reading sees the travel before its
    # step (column 10 of the row before; the rest state first), scaled by the encoder's error
    count = ref_plant.encoder_m_per_count / ref_plant.effects.encoder_gain
    lat = ref_plant.effects.latency
    read = np.r_[SilArm(cfg).stepper.y[6], ref[:-1, 10]] / count
    read = np.r_[np.full(lat, read[0]), read[: len(read) - lat]]
    dy = np.max(np.abs(c[:, 10] - ref[:, 10])) / count
    tie = np.abs(read - np.floor(read) - 0.5) <= dy
    assert np.array_equal(c[~tie, 0], ref[~tie, 0]) and np.all(np.abs(c[tie, 0] - ref[tie, 0]) <= 1)
    assert np.max(np.abs(ref[:, 4])) > 0.01  # the tip really moved
    seen = np.array(stuck)
    for on, col in ((ref_plant.effects.friction, 0), (ref_plant.effects.limits_current, 1),
                    (ref_plant.effects.backlash > 0, 2)):
        if on:  # the effect acted on the way, and let go again: stuck, at the limit, in the dead band
            assert 0 < sum(seen[:, col]) < n and sum(np.diff(seen[:, col]) != 0) > 1, col


def test_short_or_truncated_plan_fails_loudly(cfg, exe, tmp_path):
    (tmp_path / "plan").write_bytes(SilArm(cfg).plan(3))                  # 3 readings for 5 steps
    (tmp_path / "volts").write_bytes(np.zeros(5).tobytes())
    cmd = [str(exe), "--stepper", str(tmp_path / "plan"), "--volts", str(tmp_path / "volts"),
           "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "out of pre-drawn sensor noise" in r.stderr
    (tmp_path / "plan").write_bytes((tmp_path / "plan").read_bytes()[:-10])
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "plan too short" in r.stderr
