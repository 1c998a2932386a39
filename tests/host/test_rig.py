"""The rig's effects in the finite-element plant (flexarm.rig.RigStepper), each against a closed
form or an independent result: friction's breakaway voltage and its stop against the exact
event of the same linear plant, no creep when stuck, the compliant drive's two-mass frequency
against the exact frequency equation, the lost motion of the backlash, the reduction to the
rigid plant, the sensor errors and the latency's exact shift."""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from flexarm import config, modes, paths, rig
from flexarm import plant as fe
from flexarm.sil.arm import SilArm
from flexarm.bench.bench_rig import exact_stop

DEFAULT = paths.ROOT / "host" / "configs" / "default.toml"


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


def variant(cfg, ranges=True, **fields):
    """The config with fields replaced: variant(cfg, **{"rig.coulomb_friction": 0.2});
    ranges=False for a limit no config may ask for (config.validate)."""
    d = cfg.to_dict()
    for name, value in fields.items():
        sec, _, f = name.partition(".")
        d.setdefault(sec, {})[f] = value
    return config.validate(d, ranges=ranges)


def breakaway_volts(cfg, static):
    """u_b = R F_s r_1 / K_tau: the voltage whose stall force equals the static friction."""
    m = cfg.motor
    return m.resistance * static * cfg.carriage.pinion_radius / m.torque_constant


def test_default_config_has_no_effects(cfg):
    assert rig.effects(cfg) == rig.Effects() and rig.effects(cfg).active() == {}
    st = rig.RigStepper(cfg)
    assert st.linear and list(st.modes) == [(False, False)]


def test_sections_at_their_defaults_change_nothing(cfg):
    """[rig] and a stiff [drive] with every field at its default step exactly as without them."""
    quiet = variant(cfg, **{"drive.compliance": 0.0, "rig.latency_steps": 0})
    a, b = SilArm(cfg), SilArm(quiet)
    volts = 2.0 * np.sin(np.arange(400) * 0.02)
    for v in volts:
        assert a.sensors() == b.sensors()
        a.step(v)
        b.step(v)
        assert np.array_equal(a.y, b.y)


@pytest.mark.parametrize("ratio", [1.0, 1.5])
@pytest.mark.parametrize("compliance", [0.0, 2e-5])
def test_breakaway_at_the_closed_form_voltage(cfg, ratio, compliance):
    """Ramp the voltage from 0 in steps of dV: the carriage stays stuck until the stall force
    K_tau u / (R r_1) passes the static friction F_s, and starts within one step of u_b."""
    c = variant(cfg, **{"rig.coulomb_friction": 0.2, "rig.static_friction_ratio": ratio, "drive.compliance": compliance})
    st = rig.RigStepper(c)
    ub = breakaway_volts(c, st.effects.static)
    dV = 1e-3
    lag = 0.0
    if compliance:
        # the motor follows the ramp on the drive's spring: a second-order lag 2 zeta / omega of
        # the ramp rate, in volts (omega, zeta of the motor on its spring against a held carriage)
        m, r1 = c.motor, c.carriage.pinion_radius
        mm = m.rotor_inertia / r1**2 + m.shaft_inertia / m.shaft_radius**2
        damp = (m.rotor_friction / r1**2 + m.shaft_friction / m.shaft_radius**2) + m.torque_constant * m.back_emf_constant / (
            m.resistance * r1**2
        )
        om = math.sqrt(1 / compliance / mm)
        lag = damp / (mm * om**2) * dV / c.loop.sample_period
    k, u = 0, 0.0
    base0 = st.y[1]
    while st.stuck:
        assert u < ub + dV + lag, "still stuck beyond the breakaway voltage"
        st.step(u)
        if st.stuck and not compliance:  # held: on a rigid drive nothing varies within a step
            assert abs(st.y[1] - base0) <= 1e-15
        k += 1
        u = k * dV
    started = (k - 1) * dV  # the voltage of the step in which it slipped
    assert ub - 1e-12 <= started + 1e-12 and started < ub + dV + lag, (started, ub)


def test_stuck_carriage_does_not_creep(cfg):
    """Below breakaway under steady forces the carriage does not move at all: every sub-step
    ends at zero velocity and nothing varies within it (10 s at 99 % of u_b: only round-off)."""
    c = variant(cfg, **{"rig.coulomb_friction": 0.2})
    st = rig.RigStepper(c)
    ub = breakaway_volts(c, 0.2)
    x0 = st.y[1]
    for _ in range(10000):
        st.step(0.99 * ub)
        assert st.stuck
    assert abs(st.y[1] - x0) <= 1e-15


def test_stuck_under_a_vibrating_beam_moves_by_the_substep_order_only(cfg):
    """With the beam ringing, the held force of a stuck sub-step balances the carriage on
    average only: it moves within each sub-step by the jerk times h^3/12 and back; the largest
    excursion falls like h^2 (N = T/h sub-steps of h^3), so it is no creep."""
    worst = []
    for sub in (4, 8):
        c = variant(cfg, **{"rig.coulomb_friction": 0.2, "plant.substeps": sub})
        st = rig.RigStepper(c)
        ub = breakaway_volts(c, 0.2)
        xs = []
        for k in range(3000):
            st.step(0.5 * ub, F=0.02 if 100 <= k < 150 else 0.0)  # a tip force pulse rings the beam
            assert st.stuck
            xs.append(st.y[1])
        worst.append(np.max(np.abs(np.array(xs) - xs[0])))
    assert worst[0] < 1e-9  # against 3.8e-6 m per encoder count
    assert worst[1] <= worst[0] / 3, worst  # h^2: 4x for half the sub-step


@pytest.mark.parametrize("substeps", [4, 16])
def test_sliding_carriage_stops_where_the_exact_event_puts_it(cfg, substeps):
    """Slide at 1 V, then 0 V: the carriage decelerates under Coulomb friction, viscous damping
    and back-EMF and sticks. Reference: the same linear plant with -F_c held, its velocity's
    zero found exactly (matrix exponentials, Brent). The scheme stops in the sub-step of the
    event; it moves at most v_s h / 2 <= F_c g h / 2 there (v_s <= F_c g at that sub-step's
    start, g the sub-step's velocity response), and stays."""
    Fc = 0.2
    c = variant(cfg, **{"rig.coulomb_friction": Fc, "plant.substeps": substeps, "beam.kelvin_voigt": 0.05})
    st = rig.RigStepper(c)
    for _ in range(2000):
        st.step(1.0)
    # steady sliding (the beam settled: its first mode damped at 50 %): the closed-form speed
    # (F_motor - F_c) / c_total
    m, cr, r1 = c.motor, c.carriage, c.carriage.pinion_radius
    c_total = (
        cr.rack_damping
        + m.rotor_friction / r1**2
        + m.shaft_friction / m.shaft_radius**2
        + m.torque_constant * m.back_emf_constant / (m.resistance * r1**2)
    )
    v1 = float(st._rows["base_velocity"] @ st.x)
    assert v1 == pytest.approx((m.torque_constant / (m.resistance * r1) - Fc) / c_total, rel=1e-6)
    x1 = st.x.copy()
    stop = None
    for k in range(300):
        st.step(0.0)
        if st.stuck and stop is None:
            stop = (k, st.y[1])
        if stop is not None:
            assert st.stuck
    t_stop, x_stop = exact_stop(st, x1, Fc)
    T = c.loop.sample_period
    h = T / substeps
    assert stop[0] == int(t_stop / T)  # the control step of the event
    g = st.modes[(False, False)].g
    assert abs(stop[1] - st._C[1] @ x_stop) <= Fc * g * h / 2


def two_mass_frequencies(cfg, k, count):
    """Exact natural frequencies (rad/s) of the beam on a carriage that a motor body pulls
    through a spring k: the rack system's frequency equation with the carriage's mass replaced
    by M_0 + m_m k / (k - m_m omega^2) (the motor's dynamic mass), cleared of its pole."""
    s = modes.scales(cfg)
    m, r1 = cfg.motor, cfg.carriage.pinion_radius
    mm = (m.rotor_inertia / r1**2 + m.shaft_inertia / m.shaft_radius**2) / s.mass
    mc = cfg.carriage.mass / s.mass
    kn = k * s.length**3 / s.EI

    def f(beta):
        a = modes.frequency_determinant(beta, s.mu, s.j, 0.0)
        b = modes.frequency_determinant(beta, s.mu, s.j, 1.0) - a  # the determinant is linear in m0
        return (kn - mm * beta**4) * (a + b * mc) + b * mm * kn

    roots, b0 = [], 0.05
    while len(roots) < count:
        b1 = b0 * 1.002
        if f(b0) * f(b1) < 0:
            roots.append(brentq(f, b0, b1, xtol=1e-14))
        b0 = b1
    return np.array(roots) ** 2 / s.T0


def test_two_mass_frequency_matches_its_closed_form(cfg):
    """Stiff beam: the drive's mode is the two-mass one, omega^2 = k (1/m_m + 1/m_c), m_c the
    carriage with beam and payload; its error is the beam's coupling, of order (omega /
    omega_beam)^2 times the beam's share of m_c."""
    # E x 1e4 is beyond beam.youngs_modulus' range (a limit, not a beam)
    c = variant(cfg, ranges=False, **{"drive.compliance": 2e-5, "beam.youngs_modulus": 70e9 * 1e4})
    k = 1 / 2e-5
    m, r1 = c.motor, c.carriage.pinion_radius
    mm = m.rotor_inertia / r1**2 + m.shaft_inertia / m.shaft_radius**2
    s = modes.scales(c)
    mc = c.carriage.mass + s.mass + c.payload.mass
    closed = math.sqrt(k * (1 / mm + 1 / mc))
    got = rig.RigStepper(c).model.natural_frequencies()
    beam1 = modes.clamped_free_modes(c, 1).omega[0]
    share = (s.mass + c.payload.mass) / mc
    assert got[0] == pytest.approx(closed, rel=share * (closed / beam1) ** 2)


def test_compliant_drive_frequencies_against_the_exact_equation(cfg):
    """The default beam on a compliant drive: the FE plant's first four frequencies (the beam's
    and the drive's mode among them) against the exact frequency equation, within the
    element's error (the rigid drive's bench: ~1e-5 at the third mode, 20 elements)."""
    c = variant(cfg, **{"drive.compliance": 2e-5})
    got = rig.RigStepper(c).model.natural_frequencies()[:4]
    exact = two_mass_frequencies(c, 1 / 2e-5, 4)
    np.testing.assert_allclose(got, exact, rtol=1e-4)
    assert np.any(np.abs(exact / (2 * np.pi) - 150) < 10)  # the drive's own mode is among them


def test_stiff_drive_reduces_to_the_rigid_plant(cfg):
    """compliance -> 0 approaches today's plant (motor lumped into the carriage): the tip's
    difference falls in proportion to the compliance."""
    volts = 3.0 * np.sin(2 * np.pi * 1.3 * np.arange(1500) * 1e-3)

    def tips(c):
        st = rig.RigStepper(c)
        out = []
        for v in volts:
            st.step(v)
            out.append(st.y[0])
        return np.array(out)

    rigid = tips(cfg)
    d = [np.max(np.abs(tips(variant(cfg, **{"drive.compliance": cd})) - rigid)) for cd in (1e-6, 1e-7)]
    assert d[0] < 1e-4 * np.max(np.abs(rigid))
    assert d[1] == pytest.approx(d[0] / 10, rel=0.2), d


@pytest.mark.parametrize("coulomb", [0.0, 0.3])
def test_lost_motion_on_reversal_is_the_backlash(cfg, coulomb):
    """Slide forward at constant volts, then back: the encoder's motor travel leads the carriage
    by d = x_m - x_b = +(b/2 + f/k) forward and -(b/2 + f/k) back, f = F_c + c_s |v| the force
    the spring pushes with, so the lost motion of the reversal is b + (2 F_c + c_s (|v_f| +
    |v_b|)) / k. What is left of the beam's ringing (its root force at the sample) bounds the
    rest."""
    b, comp = 2e-4, 2e-5
    c = variant(
        cfg,
        **{
            "drive.compliance": comp,
            "drive.backlash": b,
            "rig.coulomb_friction": coulomb,
            "task.force_amplitude": 0.0,
            "task.moment_amplitude": 0.0,
            "beam.kelvin_voigt": 0.02,  # the beam settles within the phases (5 % damping)
        },
    )
    st = rig.RigStepper(c)
    root = st.model.C[st.model.output_names.index("root_force")]
    seen = {}
    for phase, u in (("forward", 1.0), ("back", -1.0)):
        for _ in range(1500):
            st.step(u)
        seen[phase] = (float(st._rows["base_velocity"] @ st.x), st.y[6] - st.y[1], abs(float(root @ st.x)))
    (vf, df, rf), (vb, db, rb) = seen["forward"], seen["back"]
    assert vf > 0.1 and vb < -0.1 and df > b / 2 and db < -b / 2
    cs = c.carriage.rack_damping
    lost = b + (2 * coulomb + cs * (abs(vf) + abs(vb))) * comp
    assert abs((df - db) - lost) <= (rf + rb) * comp + 1e-12, (df - db, lost)


def test_sensor_errors_give_the_documented_readings(cfg):
    """Encoder (1 + e) x_m in counts, strain (1 + g) eps + offset, wrist force and moment plus
    their offsets: exact, with the noise switched off."""
    errs = {
        "rig.encoder_scale_error": 0.01,
        "rig.strain_gain_error": -0.05,
        "rig.strain_offset": 2e-6,
        "rig.force_offset": 0.02,
        "rig.moment_offset": -1e-3,
        "sensors.strain_noise": 0.0,
        "sensors.force_noise": 0.0,
        "sensors.moment_noise": 0.0,
    }
    c = variant(cfg, **errs)
    clean = variant(cfg, **{k: v for k, v in errs.items() if k.startswith("sensors.")})
    a, b = SilArm(c), SilArm(clean)
    for v in 2.0 * np.sin(np.arange(300) * 0.03):
        a.step(v)
        b.step(v)
        ra, rb = a.sensors(), b.sensors()
        assert ra["encoder_counts"] == round(b.stepper.y[6] * 1.01 / b.encoder_m_per_count)
        assert rb["encoder_counts"] == round(b.stepper.y[6] / b.encoder_m_per_count)
        assert ra["root_strain"] == pytest.approx(0.95 * rb["root_strain"] + 2e-6, rel=1e-15, abs=1e-21)
        assert ra["tip_force"] == pytest.approx(rb["tip_force"] + 0.02, rel=1e-15, abs=1e-18)
        assert ra["tip_moment"] == pytest.approx(rb["tip_moment"] - 1e-3, rel=1e-15, abs=1e-18)


@pytest.mark.parametrize("latency", [1, 3])
def test_latency_is_an_exact_shift(cfg, latency):
    """With k steps of latency the firmware gets the reading of k steps ago, noise and all; the
    first reading stands in for the ones before the run."""
    a, b = SilArm(cfg), SilArm(variant(cfg, **{"rig.latency_steps": latency}))
    ra, rb = [], []
    for v in 2.0 * np.sin(np.arange(200) * 0.05):
        ra.append(a.sensors())
        rb.append(b.sensors())
        a.step(v)
        b.step(v)
    assert rb == [ra[max(0, i - latency)] for i in range(len(ra))]
    b.reset()  # the buffer starts empty again
    assert b.sensors() == ra[0]


def test_jitter_is_seeded_and_bounded(cfg):
    c = variant(cfg, **{"rig.jitter": 4e-4})
    a, b = SilArm(c), SilArm(c)
    da = [a.frame_delay() for _ in range(1000)]
    assert da == [b.frame_delay() for _ in range(1000)]
    assert 0.0 <= min(da) and max(da) < 4e-4 and np.mean(da) == pytest.approx(2e-4, rel=0.05)
    a.reset()
    assert [a.frame_delay() for _ in range(1000)] == da
    assert SilArm(cfg).frame_delay() == 0.0


def _current_limited(cfg, **more):
    return variant(cfg, **{"rig.current_limited": True, "motor.current_limit": 2.0, **more})


def _centre_of_mass(st):
    """Position (m) and velocity (m/s) of the whole arm's centre of mass, from the modal state."""
    p = st.model
    s = p.scales
    na = p._na
    full = np.zeros(2 * p.elements + 2)
    full[0::2] = 1.0
    row = np.r_[full[p._act], np.ones(na - len(p._act))] @ p.M  # translation, mass-weighted
    total = row @ np.r_[full[p._act], np.ones(na - len(p._act))]
    q = p._Phi @ (st.x[:na] / p._S)
    v = p._Phi @ st.x[na : 2 * na]
    return (row @ q) / total * s.length, (row @ v) / total * s.length / s.T0, total * s.mass


@pytest.mark.parametrize("inductance", [0.0, 2e-3])
def test_current_limit_holds_newtons_motion(cfg, inductance):
    """24 V against a 2 A limit, no friction or damping anywhere: while the drive holds the
    current, the one external force is K_tau I / r_1, so the centre of mass moves as F t / M
    exactly, flexible beam or not. L = 0: from the start; L > 0: once the current has risen, at
    the limit it stays (and passes it by at most its rise over one sub-step). Tolerance: the
    ZOH's own accuracy on the rigid-body motion, u ||A h||_1 per sub-step (the stiff top modes'
    scaling and squaring)."""
    c = _current_limited(
        cfg,
        **{
            "carriage.rack_damping": 0.0,
            "motor.rotor_friction": 0.0,
            "motor.shaft_friction": 0.0,
            "motor.inductance": inductance,
        },
    )
    st = rig.RigStepper(c)
    m, r1 = c.motor, c.carriage.pinion_radius
    force = m.torque_constant * 2.0 / r1
    T, sub = c.loop.sample_period, c.plant.substeps
    norm = np.linalg.norm(st.model.A * T / sub / st.model.scales.T0, 1)
    held, v_prev = None, None
    for k in range(1, 201):
        st.step(24.0)
        x, v, mass = _centre_of_mass(st)
        tol = k * sub * norm * np.finfo(float).eps
        if inductance == 0:
            assert st.last_mode.current
            assert x == pytest.approx(force * (k * T) ** 2 / (2 * mass), rel=tol)
            assert v == pytest.approx(force * k * T / mass, rel=tol)
        else:
            i = st.x[st._ix] * st._iscale
            rise = (24.0 + m.resistance * 2.0 + m.back_emf_constant / r1 * abs(v)) / m.inductance * T / sub
            assert abs(i) <= 2.0 + rise
            if st.last_mode.current:
                if held is not None:  # one more step at the limit: momentum up by F T
                    assert (v - v_prev) * mass == pytest.approx(force * T, rel=tol * 20)
                held = k
            v_prev = v
    if inductance:
        assert held == 200


def test_current_limit_switch_against_the_exact_event(cfg):
    """6 V against a 2 A limit from rest: the current-driven motion until the back-EMF brings
    i = (u - K_b v_m / r_1)/R down to the limit, then the voltage-driven one. Reference: the
    same two linear systems, the switch found exactly (matrix exponentials, Brent). The scheme
    switches at the first sub-step start past the event; the force is continuous there, so
    the late switch costs at most c_e a h^2 / 2 of impulse (c_e the back-EMF damping, a the
    carriage's acceleration), i.e. c_e a h g / 2 of carriage velocity."""
    c = _current_limited(cfg)
    st = rig.RigStepper(c)
    m, r1 = c.motor, c.carriage.pinion_radius
    u, limit = 6.0, 2.0
    T = c.loop.sample_period
    h = T / c.plant.substeps
    vel, held = [], []
    for _ in range(120):
        st.step(u)
        vel.append(float(st._rows["base_velocity"] @ st.x))
        held.append(st.last_mode.current)
    plants = {cur: fe.Plant.from_config(c, rig=rig.rig_drive(c, st.effects, current_drive=cur)) for cur in (0, 1)}

    def state(cur, x0, w, t):
        p = plants[cur]
        nx = p._nx
        aug = np.zeros((nx + 5, nx + 5))
        aug[:nx, :nx], aug[:nx, nx:] = p.A, p.B
        E = sla.expm(aug * t / p.scales.T0)
        return E[:nx, :nx] @ x0 + E[:nx, nx:] @ (np.array(w, float) * p.input_scale())

    x0 = plants[0].initial_state()
    vm = st._rows["base_velocity"]  # the motor is the carriage on a rigid drive
    t_switch = brentq(
        lambda t: (u - st.emf * (vm @ state(1, x0, [limit, 0, 0, 0, 0], t))) / m.resistance - limit, 1e-4, 0.1
    )
    x_switch = state(1, x0, [limit, 0, 0, 0, 0], t_switch)
    c_e = m.torque_constant * m.back_emf_constant / (m.resistance * r1**2)
    accel = np.max(np.abs(np.diff(np.r_[0.0, vel]))) / T
    bound = c_e * accel * h * st.modes[(True, False)].g / 2
    assert 0.005 < t_switch < 0.1 and held[0] and not held[-1]
    for k in range(1, 121):
        t = k * T
        ref = state(1, x0, [limit, 0, 0, 0, 0], t) if t < t_switch else state(0, x_switch, [u, 0, 0, 0, 0], t - t_switch)
        assert abs(vel[k - 1] - vm @ ref) <= bound, (k, vel[k - 1], vm @ ref, bound)
