"""beam.inverse_dynamics on the fft line (the default contour) against Hosono's series at tight
settings, with Hosono's own errors modelled: where the two differ it must be by Hosono's pole
crossing and bias, both known in closed form."""

import json
import math
import tomllib

import numpy as np
import pytest

from flexarm import beam, config
from flexarm.paths import DEFAULT_CONFIG as DEFAULT
from flexarm.timegrid import inverse_grid

LAM = 0.15
EPS = np.finfo(float).eps
HOSONO_TIGHT = 6.0          # Hosono's nodes reach 6 omega_c (band limit e^-36) instead of 4.5
ARMS = {"default": {}, "0.8 m, 0.12 kg": {"beam__length": 0.8, "payload__mass": 0.12}}


def make_cfg(**changes):
    d = tomllib.loads(DEFAULT.read_text())
    d["inverse"]["sample_period"] = 2e-3
    for key, value in changes.items():
        section, name = key.split("__")
        d[section][name] = value
    return config.validate(d)


def residues(cfg, poles, n=32):
    """Residues of U, W_b and Y(lambda l) of the band-limited task at the poles (small circles)."""
    arm, wc = beam.RackArm.from_config(cfg), beam.band_limit(cfg)
    theta = 2 * np.pi * (np.arange(n) + 0.5) / n
    r = 1e-4 * np.abs(poles)[:, None] * np.exp(1j * theta)[None, :]
    s = poles[:, None] + r
    sol = arm.inverse(s, *beam.task_transforms(cfg.task, s, wc), fractions=(LAM,))
    return {k: np.mean(v * r, axis=1) for k, v in (("u", sol.u), ("w_b", sol.w_b), ("y", sol.w_at[..., 0]))}


def hosono_kernel(a, z):
    """E(z) = e^a / (2 cosh(a - z)), Hosono's stand-in for e^z, without overflow."""
    w = a - z
    sgn = np.where(w.real >= 0, 1.0, -1.0)
    return np.exp(a - sgn * w) / (1 + np.exp(-2 * sgn * w))


@pytest.fixture(scope="module", params=list(ARMS), ids=list(ARMS))
def pair(request):
    """fft on the whole 2 ms grid; Hosono (tight) on every 10th sample and densely around
    t = a/s_1, where its line crosses the first RHP pole; fft again at 3t for Hosono's bias."""
    kw = ARMS[request.param]
    cfg = make_cfg(**kw)
    new = beam.inverse_dynamics(cfg, lambdas=(LAM,))
    t = new.t
    a = cfg.inverse.hosono_a
    k1 = int(round(a / new.poles[0].real / cfg.inverse.sample_period))
    sub = np.unique(np.concatenate([np.arange(10, t.size, 10), np.arange(max(k1 - 25, 1), k1 + 25)]))
    ts = t[sub]
    old = beam.inverse_dynamics(make_cfg(**kw, inverse__contour="hosono"), lambdas=(LAM,), t=ts,
                                hosono_cover=HOSONO_TIGHT)
    far = beam.inverse_dynamics(cfg, lambdas=(LAM,), t=3 * ts)
    return request.param, cfg, new, old, far, sub


def signals(res, sub=slice(None)):
    return {"u": res.u[sub], "w_b": res.w_b[sub], "y": res.outputs[LAM][0][sub]}


def test_hosono_differs_by_its_pole_crossing_and_bias_only(pair):
    """Hosono's series is sum_n over the poles of E(st): closing to the right also picks the RHP
    poles s_k of F, so it returns f + sum_k Res_k E(s_k t) (for s_k t << a that is Res_k e^{s_k t},
    which cancels the anticausal part: the causal inverse), and E = e^z (1 - e^{2(z - a)} + ...)
    adds the bias -e^{-2a} f(3t). With both removed, what is left is Hosono's round-off."""
    name, cfg, new, old, far, sub = pair
    a = cfg.inverse.hosono_a
    ts = new.t[sub]
    res = residues(cfg, new.poles)
    nterms = old.contour["terms_range"][1] + old.contour["euler_m"]
    for key, f_old in signals(old).items():
        f_new, f_far = signals(new, sub)[key], signals(far)[key]
        cross = sum((r * hosono_kernel(a, p * ts)).real for p, r in zip(new.poles, res[key]))
        left = f_old - f_new - cross + math.exp(-2 * a) * f_far
        # Hosono's N terms are ~e^a (|f| + |crossing|) and cancel down to f plus the crossing
        # term: round-off ~ e^a eps sqrt(N) of that
        noise = math.exp(a) * EPS * math.sqrt(nterms) * (np.abs(f_new).max() + np.abs(cross).max())
        assert np.abs(left).max() <= noise, (name, key)
        if key == "u":                          # the crossing is resolved, not noise
            assert np.abs(f_old - f_new).max() > noise, name


@pytest.mark.parametrize("pair", ["default"], indirect=True)
def test_fft_matches_hosono_at_tight_settings_on_the_default_arm(pair):
    """The fft line's accuracy contract: 1e-8 V on u, 1e-10 m on w_b and y, on the arm where Hosono was the
    automatic choice (on the long arm its crossing term is ~1 V: it was never used there)."""
    name, cfg, new, old, far, sub = pair
    d = {k: np.abs(v - signals(new, sub)[k]).max() for k, v in signals(old).items()}
    assert d["u"] <= 1e-8 and d["w_b"] <= 1e-10 and d["y"] <= 1e-10


def test_fft_reports_its_line_and_estimates(pair):
    name, cfg, new, _, _, _ = pair
    c, e = new.contour, new.error_estimate
    assert c["kind"] == "fft" and c["requested"] == "auto" and c["fft"] and "warning" not in c
    assert 0 < c["sigma_per_s"] < new.poles[0].real
    assert c["period_s"] > cfg.task.end_time
    assert c["nodes"] < 10000               # vs ~1e6 for Hosono on this grid
    est = c["fft_estimates"]
    scale = {"u_V": new.peak_voltage_V, "w_b_m": np.abs(new.w_b).max()}
    for key, value in scale.items():
        for kind in ("alias_estimate", "truncation_estimate", "roundoff_estimate", "residue_check"):
            assert est[kind][key] <= est["tolerance"] * value, (name, kind, key)
    assert e["fft_bound_V"] <= 1e-12 * new.peak_voltage_V and e["fft_bound_m"] <= 1e-12 * 0.1
    assert e["hosono_alias_V"] is None
    json.dumps(new.summary())             # the summary stays JSON-ready


def test_static_end_values_are_the_residues_at_zero(pair):
    """The step the line subtracts is the static balance: u = -R r_1 F / K_tau at the end, where
    the transients have decayed (e^{-s_1 1.5 s} < 1e-14), within the line's own estimates."""
    _, cfg, new, _, _, _ = pair
    m, task = cfg.motor, cfg.task
    u_static = -m.resistance * cfg.carriage.pinion_radius / m.torque_constant * task.force_amplitude
    assert abs(new.u[-1] - u_static) <= new.error_estimate["fft_bound_V"] + EPS * abs(u_static)
    est = new.contour["fft_estimates"]
    key = f"y_dot@{LAM:g}_m/s"
    bound = sum(est[k][key] for k in ("alias_estimate", "truncation_estimate", "roundoff_estimate"))
    assert abs(new.outputs[LAM][1][-1]) <= bound  # y' at rest


def test_fe_plant_follows_the_tip_on_the_long_arm():
    """Independent physics on the arm where the old auto rule chose the line: the FE plant
    (20 elements) driven by the fft inverse's u at mid-steps tracks the sharp tip path."""
    plant = pytest.importorskip("flexarm.plant")
    cfg = make_cfg(**ARMS["0.8 m, 0.12 kg"])
    t = inverse_grid(cfg)
    dt = cfg.inverse.sample_period
    res = beam.inverse_dynamics(cfg, t=t + dt / 2)
    task, wc = cfg.task, beam.band_limit(cfg)
    F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t + dt / 2, wc)
    M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t + dt / 2, wc)
    tip = plant.Plant.from_config(cfg, input="voltage").simulate(t, res.u, F, M).tip
    err = tip - beam.tip_move(task, t)[0]
    # as on the default arm (tests/host/test_invert.py): the hold's error, measured 4.3e-6 m here
    assert np.max(np.abs(err)) < 1e-4
