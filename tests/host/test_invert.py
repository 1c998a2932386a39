"""Time-domain inverse dynamics (beam.inverse_dynamics) and `flexarm invert`, verified by forward
finite-element simulation (flexarm.plant)."""

import csv
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from flexarm import beam, config
from flexarm.timegrid import inverse_grid
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"
DT = 2e-3  # coarser than the default 1 ms: keeps the suite fast, the checks are the same


def make_cfg(ranges=True, **changes):
    """Default config with `section.field=value` changes and the coarse grid (ranges=False: a
    limit the config's ranges refuse, for the mathematics alone)."""
    d = tomllib.loads(DEFAULT.read_text())
    d["inverse"]["sample_period"] = DT
    for key, value in changes.items():
        section, name = key.split("__")
        d[section][name] = value
    return config.validate(d, ranges=ranges)


def mid_grid(cfg):
    """Step grid t_k and the mid-step times where the held inputs are sampled."""
    t = inverse_grid(cfg)
    return t, t + 0.5 * cfg.inverse.sample_period


def loads(cfg, t):
    """The band-limited tip loads the inverse assumed."""
    task, wc = cfg.task, beam.band_limit(cfg)
    return (
        beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t, wc),
        beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t, wc),
    )


def move_rms(cfg, t, err):
    task = cfg.task
    inside = (t >= task.move_start) & (t <= task.move_start + task.move_duration)
    return float(np.sqrt(np.mean(err[inside] ** 2)))


@pytest.fixture(scope="module")
def default_run():
    cfg = make_cfg()
    t, tm = mid_grid(cfg)
    return cfg, t, beam.inverse_dynamics(cfg, lambdas=(0.3,), t=tm)


def test_fe_plant_driven_by_u_follows_the_desired_tip(default_run):
    plant = pytest.importorskip("flexarm.plant")
    cfg, t, res = default_run
    F, M = loads(cfg, t + DT / 2)
    sim = plant.Plant.from_config(cfg, input="voltage").simulate(t, res.u, F, M)
    err = sim.tip - beam.tip_move(cfg.task, t)[0]
    assert move_rms(cfg, t, err) < 0.01 * cfg.task.stroke
    # measured 2e-5 m with 2 ms steps (1e-7 m with 1 ms); a wrong sign in eq. 14 costs millimetres
    assert np.max(np.abs(err)) < 1e-4
    assert res.contour["kind"] == "fft"


def test_fe_plant_driven_by_w_b_follows_the_desired_tip(default_run):
    plant = pytest.importorskip("flexarm.plant")
    cfg, t, _ = default_run
    res = beam.inverse_dynamics(cfg, t=t)  # base displacement on the step instants
    F, M = loads(cfg, t + DT / 2)
    sim = plant.Plant.from_config(cfg, input="base_motion").simulate(t, res.w_b, F, M)
    err = sim.tip - beam.tip_move(cfg.task, t)[0]
    assert move_rms(cfg, t, err) < 0.01 * cfg.task.stroke
    assert np.max(np.abs(err)) < 1e-4


def test_lambda_output_is_the_point_displacement(default_run):
    """y at lambda from the same solution: the FE plant's point output, and y' = dy/dt."""
    plant = pytest.importorskip("flexarm.plant")
    cfg, t, res = default_run
    y, yd, ydd = res.outputs[0.3]
    F, M = loads(cfg, t + DT / 2)
    sim = plant.Plant.from_config(cfg, input="voltage", fraction=0.3).simulate(t, res.u, F, M)
    np.testing.assert_allclose(sim.point, np.interp(t, t + DT / 2, y), atol=2e-4)

    def rms(x):
        return float(np.sqrt(np.mean(x**2)))

    # the truncated series rings for a few samples at the jumps of the acceleration: RMS check
    assert rms(np.gradient(y, DT)[5:-5] - yd[5:-5]) < 5e-3 * np.abs(yd).max()
    assert rms(np.gradient(yd, DT)[5:-5] - ydd[5:-5]) < 0.05 * np.abs(ydd).max()


def test_default_move_is_preactuated_and_settles_to_the_static_balance(default_run):
    cfg, t, res = default_run
    task = cfg.task
    before = res.t < task.move_start - 0.05
    assert res.preactuation_start_s is not None and res.preactuation_start_s < task.move_start
    assert 1e-3 < np.max(np.abs(res.u[before])) < 0.1
    assert np.max(np.abs(res.w_b[before])) > 1e-5  # base moves before the tip
    # final: u balances the tip force, base = stroke - static deflection
    l, EI = beam.RackArm.from_config(cfg).length, beam.RackArm.from_config(cfg).EI
    m = cfg.motor
    u_static = -m.resistance * cfg.carriage.pinion_radius / m.torque_constant * task.force_amplitude
    w_static = task.stroke - task.force_amplitude * l**3 / (3 * EI) - task.moment_amplitude * l**2 / (2 * EI)
    assert res.u[-1] == pytest.approx(u_static, rel=1e-6)
    assert res.w_b[-1] == pytest.approx(w_static, rel=1e-5)
    assert res.error_estimate["tip_inversion_max_m"] < 1e-8  # numerics only
    # the band limit moves the path by a tau^2/2 (Gaussian std tau, acceleration a = 4S/D^2)
    tau = res.contour["smoothing_std_s"]
    accel = 4 * task.stroke / task.move_duration**2
    assert res.error_estimate["band_limit_tip_max_m"] == pytest.approx(accel * tau**2 / 2, rel=1e-3)
    assert 1 < res.peak_voltage_V < cfg.motor.supply_voltage


def test_zero_task_gives_zero_input():
    cfg = make_cfg(task__stroke=0.0, task__force_amplitude=0.0, task__moment_amplitude=0.0)
    res = beam.inverse_dynamics(cfg, t=np.arange(0.0, 3.0, 0.01))
    assert np.all(res.u == 0) and np.all(res.w_b == 0)
    assert res.peak_voltage_V == 0 and res.preactuation_start_s is None


def test_superposition_of_move_and_loads(default_run):
    cfg, t, res = default_run
    every = slice(0, None, 5)
    tm = (t + DT / 2)[every]
    move = beam.inverse_dynamics(make_cfg(task__force_amplitude=0.0, task__moment_amplitude=0.0), t=tm)
    load = beam.inverse_dynamics(make_cfg(task__stroke=0.0), t=tm)
    np.testing.assert_allclose(move.u + load.u, res.u[every], atol=1e-9 * res.peak_voltage_V)
    np.testing.assert_allclose(move.w_b + load.w_b, res.w_b[every], atol=1e-12)


def test_stiff_beam_needs_the_rigid_body_voltage():
    """E x 1e6 arm: u(t) within 1 % (RMS over the move, of the peak) of the hand-derived rigid
    input u = (R r1/K_tau)(M_t x'' + c x' - F) + K_b x'/r1 along the band-limited path."""
    cfg = make_cfg(ranges=False, beam__youngs_modulus=70e15)  # E beyond any material
    t = inverse_grid(cfg) + DT / 2
    res = beam.inverse_dynamics(cfg, t=t)
    arm = beam.RackArm.from_config(cfg)
    x, xd, xdd = beam.tip_move(cfg.task, t, beam.band_limit(cfg))
    F, _ = loads(cfg, t)
    k = arm.resistance * arm.pinion_radius / arm.torque_constant
    rigid = (
        k * (arm.total_mass * xdd + arm.mechanical_damping * xd - F) + arm.back_emf_constant * xd / arm.pinion_radius
    )
    err = res.u - rigid
    assert move_rms(cfg, t, err) < 0.01 * np.max(np.abs(rigid))


def test_early_move_needs_the_two_sided_inverse():
    """A move 0.1 s after t = 0: Hosono's line would cross the first RHP pole while the bounded
    inverse is still pre-actuating. auto must pick a fixed line left of that pole, report it, and
    the result is non-causal (u != 0 before the move) and drives the FE plant along the tip path;
    Hosono forced on the same task gives the unbounded causal inverse instead."""
    plant = pytest.importorskip("flexarm.plant")
    cfg = make_cfg(task__move_start=0.1, task__force_onset=0.1, task__moment_onset=0.1)
    t, tm = mid_grid(cfg)
    res = beam.inverse_dynamics(cfg, t=tm)
    assert res.contour["kind"] == "fft" and res.contour["requested"] == "auto"
    assert res.contour["pole_crossing_bound_V"] > res.contour["tolerance_V"]
    assert 0 < res.contour["sigma_per_s"] < res.poles[0].real
    before = tm < 0.1
    assert np.max(np.abs(res.u[before])) > 1e-3 * res.peak_voltage_V
    assert res.preactuation_start_s is not None and res.preactuation_start_s < 0.1
    F, M = loads(cfg, tm)
    p = plant.Plant.from_config(cfg, input="voltage")
    desired = beam.tip_move(cfg.task, t)[0]
    err = p.simulate(t, res.u, F, M).tip - desired
    assert move_rms(cfg, t, err) < 0.01 * cfg.task.stroke
    forced = make_cfg(task__move_start=0.1, task__force_onset=0.1, task__moment_onset=0.1, inverse__contour="hosono")
    bad = beam.inverse_dynamics(forced, t=tm)
    assert bad.contour["kind"] == "hosono" and "unbounded causal part" in bad.contour["warning"]
    bad_err = p.simulate(t, bad.u, F, M).tip - desired
    assert move_rms(cfg, t, bad_err) > 10 * move_rms(cfg, t, err)


def write_config(path, **changes):
    d = tomllib.loads(DEFAULT.read_text())
    d["inverse"]["sample_period"] = 5e-3
    for key, value in changes.items():
        section, name = key.split("__")
        d[section][name] = value
    from flexarm.sil.runner import dump_toml  # flat sections, and [robust]'s inline tables

    path.write_text(dump_toml(d))
    return path


def flexarm(*args):
    return subprocess.run(
        [sys.executable, "-m", "flexarm.cli", *map(str, args)], capture_output=True, text=True, cwd=ROOT
    )


def test_cli_writes_csv_summary_and_plot(tmp_path):
    cfg_path = write_config(tmp_path / "arm.toml")
    out = tmp_path / "out"
    r = flexarm("invert", cfg_path, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "contour: fft" in r.stdout and "RHP poles" in r.stdout
    rows = list(csv.reader((out / "inverse.csv").open()))
    assert rows[0][:4] == ["t", "u", "w_b", "w_tip"]
    data = np.array(rows[1:], dtype=float)
    cfg = config.load(cfg_path)
    np.testing.assert_allclose(data[:, 0], inverse_grid(cfg))
    np.testing.assert_allclose(data[:, 3], beam.tip_move(cfg.task, data[:, 0], beam.band_limit(cfg))[0], atol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    for key in ("contour", "poles_per_s", "peak_voltage_V", "preactuation_start_s", "error_estimate"):
        assert key in summary
    assert summary["peak_voltage_V"] == pytest.approx(np.max(np.abs(data[:, 1])), rel=1e-6)
    assert (out / "inverse.png").stat().st_size > 1000


def test_cli_bad_config_exits_2_and_writes_nothing(tmp_path):
    cfg_path = write_config(tmp_path / "bad.toml", beam__length=-1.0)
    out = tmp_path / "out"
    r = flexarm("invert", cfg_path, "--out", out)
    assert r.returncode == 2
    assert "beam.length" in r.stderr
    assert not out.exists()


def test_band_limited_inverse_is_independent_of_contour_and_terms():
    """With the band limit the inverse exists: Hosono with 400 or 800 minimum terms and the
    fixed line, refined or as one FFT, give the same u and w_b (without it, the peak went 1.3,
    2.8, 6.8 V for 200, 400, 800 terms)."""
    t = np.arange(0.3, 1.7, 0.01)
    runs = [
        beam.inverse_dynamics(make_cfg(**kw), t=t)
        for kw in (
            {"inverse__contour": "hosono"},
            {"inverse__contour": "hosono", "inverse__terms": 800},
            {"inverse__contour": "line"},
            {},
        )
    ]
    assert [r.contour["kind"] for r in runs] == ["hosono", "hosono", "line", "fft"]
    for r in runs[1:]:
        np.testing.assert_allclose(r.u, runs[0].u, atol=1e-7 * runs[0].peak_voltage_V)
        np.testing.assert_allclose(r.w_b, runs[0].w_b, atol=1e-10)
    # the two lines within the refined one's tolerance (1e-8 of each signal's largest value)
    np.testing.assert_allclose(runs[3].u, runs[2].u, atol=1e-8 * runs[2].peak_voltage_V)
    np.testing.assert_allclose(runs[3].w_b, runs[2].w_b, atol=1e-8 * np.abs(runs[2].w_b).max())


def test_cli_warns_when_preactuation_starts_before_the_table(tmp_path):
    """Move at 0.05 s: the bounded inverse needs u before t = 0, which the table cannot hold."""
    cfg_path = write_config(
        tmp_path / "early.toml",
        task__move_start=0.05,
        task__force_onset=0.05,
        task__moment_onset=0.05,
        inverse__sample_period=0.01,
    )
    out = tmp_path / "out"
    r = flexarm("invert", cfg_path, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "contour: fft" in r.stdout
    assert "warning: u =" in r.stdout and "before t = 0" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contour"]["kind"] == "fft"
    assert (
        abs(summary["error_estimate"]["u_at_first_sample_V"]) >= summary["error_estimate"]["preactuation_threshold_V"]
    )
