"""flexarm.beam transfer functions: statics, bases, conditioning, FE model, poles."""

import dataclasses
import math

import numpy as np
import pytest

from flexarm import beam, config
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


@pytest.fixture(scope="module")
def arm(cfg):
    return beam.RackArm.from_config(cfg)


def test_static_inverse_is_the_cantilever_balance(arm):
    """Tip held at 0 against a constant F, M: base at -(F l^3/3EI + M l^2/2EI), drive force -F."""
    l, EI = arm.length, arm.EI
    tf = arm.inverse_tf(np.array([0.0]), fractions=[0.25, 0.5, 1.0])
    assert tf.w_b[0, 1].real == pytest.approx(-l**3 / (3 * EI), rel=1e-12)
    assert tf.w_b[0, 2].real == pytest.approx(-l**2 / (2 * EI), rel=1e-12)
    # u = R r1 / K_tau * drive force, the drive pushes with -F; a moment needs no force
    assert tf.u[0, 1].real == pytest.approx(-arm.resistance * arm.pinion_radius / arm.torque_constant, rel=1e-12)
    assert abs(tf.u[0, 2]) < 1e-12
    # deflection shape relative to the base: W = F r^2 (3l - r)/(6 EI) + M r^2/(2 EI)
    r = np.array([0.25, 0.5, 1.0]) * l
    shape_F = r**2 * (3 * l - r) / (6 * EI)
    shape_M = r**2 / (2 * EI)
    np.testing.assert_allclose(tf.w_at[0, :, 1].real - tf.w_b[0, 1].real, shape_F, rtol=1e-12)
    np.testing.assert_allclose(tf.w_at[0, :, 2].real - tf.w_b[0, 2].real, shape_M, rtol=1e-12)
    # holding a displaced tip at rest needs no voltage, and the whole beam sits there
    assert abs(tf.u[0, 0]) < 1e-12
    np.testing.assert_allclose(tf.w_at[0, :, 0].real, 1.0, rtol=1e-12)


def test_forward_static_and_low_frequency_limits(arm):
    l, EI, h = arm.length, arm.EI, arm.thickness
    f = arm.forward_tf(np.array([0.0]), input="base_motion")
    assert f.tip[0, 0].real == pytest.approx(1.0, rel=1e-12)
    assert f.tip[0, 1].real == pytest.approx(l**3 / (3 * EI), rel=1e-12)
    assert f.tip[0, 2].real == pytest.approx(l**2 / (2 * EI), rel=1e-12)
    # root curvature W''(0) = (F l + M) / EI
    assert f.root_strain[0, 1].real == pytest.approx(h / 2 * l / EI, rel=1e-12)
    assert f.root_strain[0, 2].real == pytest.approx(h / 2 / EI, rel=1e-12)
    # voltage drive at low frequency: a free mass on viscous damping, v = (K_tau/(R r1)) u / c
    s = 1e-4
    fv = arm.forward_tf(np.array([s]), input="voltage")
    damping = arm.mechanical_damping + arm.emf_damping
    expect = arm.torque_constant / (arm.resistance * arm.pinion_radius) / (damping * s)
    assert fv.tip[0, 0].real == pytest.approx(expect, rel=1e-3)


def test_bases_agree_where_all_are_finite(arm):
    """Bounded, Krylov and the paper's cos/cosh basis give the same physics at moderate s."""
    s = np.array([0.3, 2 + 5j, 30j, 1 + 80j, 10 + 300j, 500j])
    ref = arm.inverse_tf(s, fractions=[0.3, 0.7], basis="bounded")
    for other in ("trig", "krylov"):
        tf = arm.inverse_tf(s, fractions=[0.3, 0.7], basis=other)
        np.testing.assert_allclose(tf.u, ref.u, rtol=1e-7)
        np.testing.assert_allclose(tf.w_b, ref.w_b, rtol=1e-7)
        np.testing.assert_allclose(tf.w_at, ref.w_at, rtol=1e-7)
    fwd = arm.forward_tf(s, fractions=[0.5], input="voltage", basis="bounded")
    fwd_trig = arm.forward_tf(s, fractions=[0.5], input="voltage", basis="trig")
    np.testing.assert_allclose(fwd_trig.tip, fwd.tip, rtol=1e-7)
    np.testing.assert_allclose(fwd_trig.root_strain, fwd.root_strain, rtol=1e-7)


@pytest.mark.parametrize("scale", [1e3, 1e4, 1e6])
def test_trig_basis_breaks_down_where_the_bounded_one_does_not(arm, scale):
    """Sasaki & Inooka's basis loses accuracy by |s| T0 ~ 1e3 and is singular or wrong beyond; the
    bounded basis still satisfies forward(inverse) = 1 there."""
    s = scale / arm.T0 * np.array([1j, 1.0])
    good = arm.inverse_tf(s).u
    with np.errstate(all="ignore"):
        try:
            err = np.max(np.abs(arm.inverse_tf(s, basis="trig").u / good - 1))
        except np.linalg.LinAlgError:
            err = np.inf
    assert not err < 1e-4
    np.testing.assert_allclose(arm.forward_tf(s).tip[:, 0] * good[:, 0], 1.0, rtol=1e-8)


@pytest.mark.parametrize("scale", [1e2, 1e4, 1e6, 1e8])
def test_bounded_basis_stays_finite_at_large_s(arm, scale):
    """|s| T0 up to 1e8 in every direction of the right half plane and on the axis."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, 9)
    s = scale / arm.T0 * np.exp(1j * angles)
    with np.errstate(over="raise", invalid="raise"):
        tf = arm.inverse_tf(s, fractions=[0.3])
        fwd = arm.forward_tf(s, fractions=[0.3])
    for v in (tf.u, tf.w_b, tf.w_at, fwd.tip, fwd.w_b, fwd.w_at, fwd.root_strain):
        assert np.isfinite(v).all()
    # the inverse and forward problems stay consistent: forward(inverse) = identity on the tip
    np.testing.assert_allclose(fwd.tip[:, 0] * tf.u[:, 0], 1.0, rtol=1e-6)


def test_inverse_undoes_forward(arm):
    """Forward response to the inverse input reproduces the demanded tip; with loads, the
    inverse input cancels the tip motion the load alone would cause."""
    s = np.array([0.5, 3 + 40j, 20 + 200j, 5 + 1500j])
    inv = arm.inverse_tf(s, fractions=[0.4])
    for mode, drive in (("voltage", inv.u), ("base_motion", inv.w_b)):
        f = arm.forward_tf(s, fractions=[0.4], input=mode)
        for k in range(3):          # per tip metre, per N, per N m
            tip = f.tip[:, 0] * drive[:, k] + (f.tip[:, k] if k else 0.0)
            np.testing.assert_allclose(tip, 1.0 if k == 0 else 0.0, atol=1e-9 * np.abs(f.tip[:, k]).max() + 1e-12)
            pt = f.w_at[:, 0, 0] * drive[:, k] + (f.w_at[:, 0, k] if k else 0.0)
            np.testing.assert_allclose(pt, inv.w_at[:, 0, k], rtol=1e-8, atol=1e-14)


def test_transfer_functions_match_the_finite_element_plant(cfg, arm):
    """Independent check of the re-derived model: FE frequency response (flexarm.plant)."""
    plant = pytest.importorskip("flexarm.plant")
    s = np.array([0.5 + 1j, 2 + 20j, 5 + 60j, 1 + 150j, 3 + 10j])
    for mode in ("voltage", "base_motion"):
        p = plant.Plant.from_config(cfg, input=mode, elements=30, fraction=0.3)
        fr = p.frequency_response(s)
        ft = arm.forward_tf(s, fractions=[0.3], input=mode)
        np.testing.assert_allclose(fr["tip"], ft.tip, rtol=1e-4)
        np.testing.assert_allclose(fr["point"], ft.w_at[:, 0, :], rtol=1e-4)
        np.testing.assert_allclose(fr["root_strain"], ft.root_strain, rtol=1e-3)


def test_stiff_beam_needs_the_rigid_body_voltage(cfg):
    """E x 1e8: u per tip metre -> (R r1/K_tau)(M_t s^2 + c s) + K_b s / r1 (derived by hand:
    all masses move together, the drive force is K_tau (u - K_b v/r1)/(R r1))."""
    arm = dataclasses.replace(beam.RackArm.from_config(cfg), EI=beam.RackArm.from_config(cfg).EI * 1e8)
    s = np.array([1.0, 5 + 10j, 50j, 200 + 100j])
    k = arm.resistance * arm.pinion_radius / arm.torque_constant
    rigid = k * (arm.total_mass * s**2 + arm.mechanical_damping * s) + arm.back_emf_constant * s / arm.pinion_radius
    np.testing.assert_allclose(arm.inverse_tf(s).u[:, 0], rigid, rtol=1e-3)
    # and the tip force is simply reacted by the drive
    np.testing.assert_allclose(arm.inverse_tf(s).u[:, 1], -k, rtol=1e-3)


def test_poles_of_the_bare_beam_are_the_known_nmp_zeros(cfg):
    """Bare undamped beam: tip/base = (cos b + cosh b)/(1 + cos b cosh b); on real s its zeros
    are at |beta| = sqrt(2) (pi/2 + k pi). All four in the box are found, real, and they are
    zeros of the forward tip-per-base transfer function."""
    arm = dataclasses.replace(beam.RackArm.from_config(cfg), payload_mass=0.0, payload_inertia=0.0,
                              kelvin_voigt=0.0)
    rep = arm.rhp_poles(3000.0, 3000.0)
    assert rep.count == len(rep.poles) == 4
    beta = np.abs(arm.beta4(rep.poles)) ** 0.25
    np.testing.assert_allclose(beta, math.sqrt(2) * (np.pi / 2 + np.pi * np.arange(4)), rtol=1e-9)
    np.testing.assert_allclose(rep.poles.imag, 0.0, atol=1e-6)
    tip = arm.forward_tf(rep.poles, input="base_motion").tip[:, 0]
    assert np.all(np.abs(tip) < 1e-7)


def test_default_arm_poles_are_zeros_of_the_forward_tip(arm):
    rep = arm.rhp_poles(3000.0, 3000.0)
    assert rep.count == len(rep.poles) >= 1
    near = arm.forward_tf(rep.poles, input="voltage").tip[:, 0]
    away = arm.forward_tf(rep.poles * 1.1, input="voltage").tip[:, 0]
    assert np.all(np.abs(near) < 1e-7 * np.abs(away))
    # first NMP zero: payload lowers it a little from the bare beam's 58 /s
    assert 30 < rep.poles[0].real < 100


def test_task_transforms_match_their_time_functions(cfg):
    """Pieces sum to the whole transform; the pieces' inverse is the analytic time function."""
    task = cfg.task
    s = np.array([0.7 + 3j, 2 + 40j, 10 - 5j])
    whole = beam.tip_move_transform(task, s)
    pieces = sum(np.exp(-p.delay * s) * p(s) for p in beam.tip_move_pieces(task))
    np.testing.assert_allclose(pieces, whole, rtol=1e-12)
    ramp_whole = beam.ramp_transform(0.3, 0.2, 0.4, s)
    ramp_pieces = sum(np.exp(-p.delay * s) * p(s) for p in beam.ramp_pieces(0.3, 0.2, 0.4))
    np.testing.assert_allclose(ramp_pieces, ramp_whole, rtol=1e-12)
    t = np.linspace(0, 3, 301)
    x, xd, xdd = beam.tip_move(task, t)
    assert x[-1] == pytest.approx(task.stroke)
    # monotone, up to the round-off of x = sum_j c_j (t - tau_j)_+^2: after the move the terms
    # (up to 6.6 here) cancel to the stroke (0.1), each sample good to 3 eps of sum_j |c_j| (t - tau_j)^2
    terms = sum(abs(p.coef) * np.maximum(t - p.delay, 0.0) ** 2 for p in beam.tip_move_pieces(task))
    assert np.all(np.diff(x) >= -3 * np.finfo(float).eps * (terms[1:] + terms[:-1]))
    # numerical Laplace transform of x(t) against the closed form at a real s
    sr = 3.0
    tt = np.linspace(0, 40, 400001)
    xx = beam.tip_move(task, tt)[0]
    num = np.trapezoid(xx * np.exp(-sr * tt), tt)
    assert num == pytest.approx(beam.tip_move_transform(task, sr).real, rel=1e-6)


def test_band_limited_task_has_the_band_limited_transform(cfg):
    """Closed-form Gaussian-smoothed path and ramp against a numerical Laplace transform of them:
    W(s) exp((s/omega_c)^2), at real s."""
    wc = beam.band_limit(cfg)
    tt = np.linspace(0, 40, 800001)
    x = beam.tip_move(cfg.task, tt, wc)[0]
    f = beam.ramp(0.3, 0.2, 0.4, tt, wc)
    for sr in (2.0, 7.0):
        num = np.trapezoid(x * np.exp(-sr * tt), tt)
        assert num == pytest.approx(beam.tip_move_transform(cfg.task, sr, wc).real, rel=1e-6)
        num = np.trapezoid(f * np.exp(-sr * tt), tt)
        assert num == pytest.approx(beam.ramp_transform(0.3, 0.2, 0.4, sr, wc).real, rel=1e-6)
    # velocity and acceleration are the derivatives of the position
    x, xd, xdd = beam.tip_move(cfg.task, tt[:200001], wc)
    h = tt[1] - tt[0]
    np.testing.assert_allclose(np.gradient(x, h)[1:-1], xd[1:-1], atol=1e-7)
    np.testing.assert_allclose(np.gradient(xd, h)[1:-1], xdd[1:-1], atol=1e-4)


def test_displacement_at_ends_is_base_and_tip(arm, cfg):
    """The lambda-output reference of the inverse: lambda = 0 is the base, lambda = 1 the tip."""
    s = np.array([0.8 + 2j, 4 + 30j, 1 + 300j])
    tip, force, moment = beam.task_transforms(cfg.task, s)
    sol = arm.inverse(s, tip, force, moment, fractions=(0.0, 1.0))
    np.testing.assert_allclose(arm.displacement_at(0.0, s, tip, force, moment), sol.w_b, rtol=1e-12)
    np.testing.assert_allclose(arm.displacement_at(1.0, s, tip, force, moment), tip, rtol=1e-9)
    np.testing.assert_allclose(sol.w_at[:, 0], sol.w_b, rtol=1e-12)


def test_armature_inductance_matches_the_fe_plant(cfg):
    """L > 0 (current as a state in the FE plant; (1 + tau_e alpha) factor in eq. 14 here)."""
    plant = pytest.importorskip("flexarm.plant")
    import tomllib
    d = tomllib.loads(DEFAULT.read_text())
    d["motor"]["inductance"] = 2e-3
    cfg_l = config.validate(d)
    arm = beam.RackArm.from_config(cfg_l)
    s = np.array([0.5 + 1j, 2 + 20j, 5 + 60j, 3 + 400j])
    fr = plant.Plant.from_config(cfg_l, input="voltage", elements=30).frequency_response(s)
    ft = arm.forward_tf(s, input="voltage")
    np.testing.assert_allclose(fr["tip"], ft.tip, rtol=1e-4)
    # and it matters: at 400 rad/s tau_e omega = 0.4
    no_l = beam.RackArm.from_config(cfg).forward_tf(s, input="voltage").tip
    assert abs(no_l[-1, 0] / ft.tip[-1, 0] - 1) > 0.05
    # the inverse undoes it
    np.testing.assert_allclose(ft.tip[:, 0] * arm.inverse_tf(s).u[:, 0], 1.0, rtol=1e-9)
