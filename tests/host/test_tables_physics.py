"""The committed tables as the firmware stores them (float32 C literals, parsed back from
tables/*.c), checked by forward simulation on the finite-element plant (flexarm.plant), an
independent model of the beam on the rack:

* u_ff held over each step at its mid-step value, as the firmware applies it, drives the tip
  along the desired move; holding the step-start value instead lags by half a step, which is
  the dominant error of that variant;
* w_b_ref as prescribed base motion drives the tip along the move;
* y_ref + correction (what the firmware tracks) is the plant's displacement at lambda under u_ff;
* the correction cancels the static deflection between the lambda point and the tip.
"""

import re

import numpy as np
import pytest

from flexarm import config
from flexarm import paths

ROOT = paths.ROOT
TABLES = ROOT / "tables"

plant = pytest.importorskip("flexarm.plant")
beam = pytest.importorskip("flexarm.beam")


def stored(name: str) -> np.ndarray:
    """(rows, cols) float32 values of tables/fa_table_<name>.c, as the compiler stores them."""
    src = (TABLES / f"fa_table_{name}.c").read_text()
    m = re.search(r"static const float fa_table_\w+_data\[(\d+)u \* (\d+)u\] = \{(.*?)\};", src, re.S)
    rows, cols = int(m.group(1)), int(m.group(2))
    vals = np.array([np.float32(v.strip()[:-1]) for v in m.group(3).split(",") if v.strip()])
    assert vals.size == rows * cols
    return vals.astype(float).reshape(rows, cols)


@pytest.fixture(scope="module")
def case():
    cfg = config.load(ROOT / "host" / "configs" / "default.toml")
    u = stored("u_ff")[:, 0]
    dt = cfg.inverse.sample_period
    t = np.arange(u.size) * dt
    task, wc = cfg.task, beam.band_limit(cfg)
    # the plant holds the loads over each step: take them at mid-step
    F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t + dt / 2, wc)
    M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t + dt / 2, wc)
    return cfg, t, dt, u, F, M, beam.tip_move(task, t, wc)[0]


def test_u_ff_as_the_firmware_holds_it_moves_the_tip_along_the_path(case):
    cfg, t, dt, u, F, M, tip = case
    # the firmware (controller.c) holds u_ff(t + T/2) over [t, t + T]
    mid = plant.Plant.from_config(cfg, input="voltage").simulate(t, np.interp(t + dt / 2, t, u), F, M)
    err_mid = np.max(np.abs(mid.tip - tip))
    # the step-start hold, for comparison: measured 8.8e-5 m, the half-step lag
    start = plant.Plant.from_config(cfg, input="voltage").simulate(t, u, F, M)
    err_start = np.max(np.abs(start.tip - tip))
    # measured 1.0e-7 m at mid-step; what remains is the table's interpolation
    assert err_mid < 0.1 * err_start and err_mid < 1e-4 * cfg.task.stroke


def test_w_b_ref_as_base_motion_moves_the_tip_along_the_path(case):
    cfg, t, dt, u, F, M, tip = case
    w_b = stored("w_b_ref")[:, 0]
    sim = plant.Plant.from_config(cfg, input="base_motion").simulate(t, w_b, F, M)
    assert np.max(np.abs(sim.tip - tip)) < 1e-3 * cfg.task.stroke   # measured 4.9e-8 m


def test_y_ref_is_the_plant_displacement_at_lambda(case):
    cfg, t, dt, u, F, M, tip = case
    y = stored("y_ref").copy()
    y[:, 0] += stored("correction")[:, 0]   # the firmware tracks y_ref + correction
    lam = cfg.loop["lambda"]
    sim = plant.Plant.from_config(cfg, input="voltage", fraction=lam).simulate(
        t, np.interp(t + dt / 2, t, u), F, M)
    assert y.shape == (t.size, 3)
    assert np.max(np.abs(sim.point - y[:, 0])) < 1e-4 * cfg.task.stroke  # measured 2.2e-7 m
    # and y' is the rate of y (RMS of central differences; measured 1.5e-5 of the peak)
    assert np.sqrt(np.mean((np.gradient(y[:, 0], dt) - y[:, 1]) ** 2)) < 2e-3 * np.abs(y[:, 1]).max()


def test_correction_cancels_the_static_deflection_between_lambda_and_tip(case):
    """At the end of the horizon the arm is at rest under the full tip load: the correction is
    minus the deflection of the tip relative to the lambda point, which the FE plant gives."""
    cfg, t, dt, u, F, M, tip = case
    corr = stored("correction")[:, 0]
    sim = plant.Plant.from_config(cfg, input="voltage", fraction=cfg.loop["lambda"]).simulate(
        t, np.interp(t + dt / 2, t, u), F, M)
    deflection = sim.tip[-1] - sim.point[-1]
    assert abs(corr[-1]) > 1e-3                      # a real load case, not a trivial zero
    # measured 1.7e-6 relative (FE plant against the recursive compliance model)
    assert abs(corr[-1] + deflection) < 1e-3 * abs(corr[-1])


def stored_model() -> dict:
    """Fields of the committed MODEL table (fa_model_t initializer), as float32 values."""
    src = (TABLES / "fa_table_model.c").read_text()
    body = re.search(r"fa_model_t fa_table_model_data = \{(.*?)\n\};", src, re.S).group(1)
    fields = {}
    for m in re.finditer(r"\.(\w+) = (\{.*?\}|[^,\n]+),", body, re.S):
        vals = [np.float32(v.strip()[:-1]) for v in m.group(2).strip("{}").split(",") if v.strip()]
        fields[m.group(1)] = np.array(vals, dtype=np.float32).astype(float)
    return fields


def test_stored_model_and_observer_are_stable_in_float32():
    """Rounding to float32 keeps the model's modes on or inside the unit circle and the
    observer's error dynamics (I - L C) A strictly inside (measured spectral radius 0.941)."""
    f = stored_model()
    n = int(f["n"][0])
    s = 2 * n
    A = f["A"].reshape(10, 10)[:s, :s]
    C = f["C"].reshape(2, 10)[:, :s]
    L = f["L"].reshape(10, 2)[:s]
    assert not np.any(f["A"].reshape(10, 10)[s:, :]) and not np.any(f["A"].reshape(10, 10)[:, s:])
    assert np.max(np.abs(np.linalg.eigvals(A))) <= 1.0 + 1e-6
    assert np.max(np.abs(np.linalg.eigvals((np.eye(s) - L @ C) @ A))) < 0.99
