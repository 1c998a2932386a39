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
def exe():
    subprocess.run(["make", "--no-print-directory", "-C", str(ROOT / "firmware"), "plant-node",
                    f"BUILD={ROOT / 'build' / 'firmware'}"], check=True, capture_output=True)
    return fast_node.EXECUTABLE


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


def test_noise_drawn_at_once_is_the_noise_drawn_reading_by_reading(cfg):
    a, b = SilArm(cfg), SilArm(cfg)
    at_once = b.sensor_model.rng.standard_normal((50, 3))
    one_by_one = np.array([a.sensor_model.rng.standard_normal(3) for _ in range(50)])
    assert np.array_equal(at_once, one_by_one)


def python_run(plant, volts):
    rows = []
    for v in volts:
        r = plant.sensors()
        plant.step(v)
        rows.append([r["encoder_counts"], r["root_strain"], r["tip_force"], r["tip_moment"], *plant.y])
    return np.array(rows)


def test_c_stepper_gives_silarm_readings_and_outputs(cfg, exe, tmp_path):
    n = 3000
    t = np.arange(n) * cfg.loop.sample_period
    # a move and back, a stretch beyond the supply (the clip), and a few volts of noise
    volts = 3.0 * np.sin(2 * np.pi * 1.3 * t) * (t < 2.0) + np.where((t > 2.2) & (t < 2.3), 40.0, 0.0)
    volts += np.random.default_rng(5).normal(0, 0.5, n)
    ref_plant = SilArm(cfg)
    for _ in range(7):                          # a plant that has been read before (a hand-shake)
        ref_plant.sensors()
    c_plant = SilArm(cfg)
    for _ in range(7):
        c_plant.sensors()
    c = fast_node.run_stepper(c_plant, volts, tmp_path, exe)
    ref = python_run(ref_plant, volts)
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(scale[4:] > 0)
    rel = np.max(np.abs(c - ref), axis=0) / scale
    assert np.all(rel[1:] <= 1e-12), rel
    # encoder counts exactly, but rint(base / count) of two bases that differ by dy can differ
    # where base / count lies within dy / count of a half count (none seen: dy ~ 1e-14 m); each
    # reading sees the base before its step (column 5 of the row before; the rest state first)
    count = ref_plant.encoder_m_per_count
    base_read = np.r_[SilArm(cfg).base(), ref[:-1, 5]] / count
    dy = np.max(np.abs(c[:, 5] - ref[:, 5])) / count
    tie = np.abs(base_read - np.floor(base_read) - 0.5) <= dy
    assert np.array_equal(c[~tie, 0], ref[~tie, 0]) and np.all(np.abs(c[tie, 0] - ref[tie, 0]) <= 1)
    assert np.max(np.abs(ref[:, 4])) > 0.01          # the tip really moved


def test_short_or_truncated_plan_fails_loudly(cfg, exe, tmp_path):
    fast_node.write_plan(tmp_path / "plan", SilArm(cfg), None, 10, 3)     # 3 readings for 5 steps
    (tmp_path / "volts").write_bytes(np.zeros(5).tobytes())
    cmd = [str(exe), "--stepper", str(tmp_path / "plan"), "--volts", str(tmp_path / "volts"),
           "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "out of pre-drawn sensor noise" in r.stderr
    (tmp_path / "plan").write_bytes((tmp_path / "plan").read_bytes()[:-10])
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "plan too short" in r.stderr
