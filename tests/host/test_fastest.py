"""The armature current of the exact inverse and `flexarm invert --fastest` (flexarm.fastest)."""

import csv
import json
import tomllib

import numpy as np
import pytest

from flexarm import beam, cli, config, fastest
from flexarm.paths import DEFAULT_CONFIG as DEFAULT
from flexarm.timegrid import inverse_grid


def data(**changes):
    d = tomllib.loads(DEFAULT.read_text())
    d["inverse"]["sample_period"] = 5e-3          # coarse: same code paths, a fraction of the cost
    d["task"]["end_time"] = 2.0
    for key, value in changes.items():
        section, name = key.split("__")
        d[section][name] = value
    return d


def make_cfg(**changes):
    return config.validate(data(**changes))


def write_config(path, **changes):
    from flexarm.sil.runner import dump_toml  # flat sections, and [robust]'s inline tables

    path.write_text(dump_toml(data(**changes)))
    return path


def test_current_is_voltage_minus_back_emf_over_r():
    """Without inductance i = (u - K_b w_b'/r_1)/R, with w_b' the inverse's own y' at lambda = 0."""
    cfg = make_cfg()
    res = beam.inverse_dynamics(cfg, lambdas=(0.0,))
    m, r1 = cfg.motor, cfg.carriage.pinion_radius
    want = (res.u - m.back_emf_constant * res.outputs[0.0][1] / r1) / m.resistance
    np.testing.assert_allclose(res.current, want, atol=1e-12 * np.abs(want).max())
    assert res.summary()["peak_current_A"] == pytest.approx(np.abs(want).max(), rel=1e-12)


def test_current_converges_to_the_fe_plants_current_state():
    """With L = 2 mH the FE plant carries the current as a state: driven by the inverse's u at
    mid-steps it reproduces the inverse's current, with the hold's O(dt^2) error (1 ms and 2 ms)."""
    plant = pytest.importorskip("flexarm.plant")
    errors = []
    for dt in (2e-3, 1e-3):
        cfg = make_cfg(inverse__sample_period=dt, motor__inductance=2e-3)
        t = inverse_grid(cfg)
        mid = beam.inverse_dynamics(cfg, t=t + dt / 2)
        at = beam.inverse_dynamics(cfg, t=t)
        task, wc = cfg.task, beam.band_limit(cfg)
        F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t + dt / 2, wc)
        M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t + dt / 2, wc)
        sim = plant.Plant.from_config(cfg, input="voltage").simulate(t, mid.u, F, M)
        errors.append(np.abs(np.asarray(sim.current) - at.current).max())
        peak = np.abs(at.current).max()
    assert errors[1] < 0.01 * peak
    assert errors[0] / errors[1] > 3.0          # second order: 4 for a halved step


@pytest.mark.parametrize("limit_A,bound", [(5.0, "current"), (50.0, "voltage")])
def test_bisection_finds_what_a_scan_of_durations_finds(limit_A, bound):
    """Every scanned duration shorter than the bracket's infeasible end breaks a limit, every one
    from its feasible end on keeps both (a geometric scan of the horizon and a fine one around
    the answer)."""
    cfg = make_cfg(motor__current_limit=limit_A)
    margin = 0.8
    fast = fastest.fastest_move(cfg, margin)
    assert fast.limited_by == bound
    lo, hi = fast.bracket_s
    assert 0 < hi - lo <= 1e-4 and hi == fast.duration_s
    assert fast.peak_voltage_V <= margin * cfg.motor.supply_voltage and fast.peak_current_A <= limit_A
    d_max = cfg.task.end_time - cfg.task.move_start
    scan = np.unique(np.concatenate([np.geomspace(10 * cfg.inverse.sample_period, 0.999 * d_max, 10),
                                     hi + 2e-4 * np.arange(-3, 4)]))
    for d in scan:
        u, i = fastest.peaks(beam.inverse_dynamics(fastest.with_duration(cfg, d), t=fastest.peak_grid(cfg)))
        ok = u <= margin * cfg.motor.supply_voltage and i <= limit_A
        assert ok == (d >= hi), (d, u, i)
    # the binding limit is reached at the answer, up to what the 1e-4 s bracket changes: the
    # peaks go like D^-2 at most (acceleration), so by 2e-4/D
    used = {"voltage": fast.peak_voltage_V / fast.voltage_limit_V, "current": fast.peak_current_A / limit_A}
    assert 1 - 2e-4 / fast.duration_s <= used[bound] <= 1


def test_cli_fastest_writes_the_inverse_at_that_duration(tmp_path, capsys):
    cfg_path = write_config(tmp_path / "arm.toml")
    out = tmp_path / "out"
    assert cli.main(["invert", str(cfg_path), "--fastest", "--margin", "0.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith("fastest move:"))
    summary = json.loads((out / "summary.json").read_text())
    fast = summary["fastest"]
    assert f"{fast['duration_s']:.4f} s" in line and fast["margin"] == 0.5
    assert "peak |u|" in text and "peak armature current" in text
    rows = list(csv.reader((out / "inverse.csv").open()))
    assert rows[0][-1] == "i"
    table = np.array(rows[1:], dtype=float)
    cfg = config.load(cfg_path)
    assert np.abs(table[:, 1]).max() <= 0.5 * cfg.motor.supply_voltage
    assert np.abs(table[:, -1]).max() <= cfg.motor.current_limit
    # the written tip path is the move of that duration
    at = fastest.with_duration(cfg, fast["duration_s"])
    np.testing.assert_allclose(table[:, 3], beam.tip_move(at.task, table[:, 0], beam.band_limit(at))[0],
                               atol=1e-9)
    # the table's samples peak at most where the continuous inverse does
    assert summary["peak_current_A"] <= fast["peak_current_A"]
    assert summary["peak_voltage_V"] <= fast["peak_voltage_V"]


@pytest.mark.parametrize("args,changes,message", [
    (["--fastest", "--margin", "0"], {}, "--margin must be in (0, 1], got 0"),
    (["--fastest", "--margin", "1.5"], {}, "--margin must be in (0, 1], got 1.5"),
    (["--fastest", "--margin", "nan"], {}, "--margin must be in (0, 1], got nan"),
    (["--margin", "0.5"], {}, "--margin applies to --fastest only"),
    (["--fastest"], {"motor__current_limit": 0.01}, "no move duration up to 1.5 s"),
    (["--fastest"], {"task__stroke": 0.0}, "task.stroke is 0"),
])
def test_cli_fastest_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args, changes, message):
    cfg_path = write_config(tmp_path / "arm.toml", **changes)
    out = tmp_path / "out"
    assert cli.main(["invert", str(cfg_path), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_limit_of_the_static_load():
    """The tip force alone needs r_1 F / K_tau amperes for good: a current limit below that has
    no answer, one twice that an answer with a long move."""
    cfg = make_cfg(task__end_time=5.0)
    m, task = cfg.motor, cfg.task
    i_static = cfg.carriage.pinion_radius * task.force_amplitude / m.torque_constant
    with pytest.raises(fastest.Infeasible, match="no move duration"):
        fastest.fastest_move(make_cfg(task__end_time=5.0, motor__current_limit=0.9 * i_static), 1.0)
    fast = fastest.fastest_move(make_cfg(task__end_time=5.0, motor__current_limit=2 * i_static), 1.0)
    assert fast.limited_by == "current" and 1.5 < fast.duration_s < 4.5
