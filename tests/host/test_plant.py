"""flexarm.plant: the finite-element plant against independent references.

References: the exact frequency equations (flexarm.modes), beam statics, the rigid-body
DC-motor/rack model derived here, the exact Laplace-domain transfer functions (flexarm.beam),
and the plant's own two drive formulations against each other.
"""

import numpy as np
import pytest
from scipy.signal import lsim

from flexarm import beam, modes, plant


UNDAMPED = dict(
    beam__kelvin_voigt=0.0, carriage__rack_damping=0.0, motor__rotor_friction=0.0, motor__shaft_friction=0.0
)
PAYLOADS = [dict(), dict(payload__mass=0.0, payload__inertia=0.0), dict(payload__mass=0.2, payload__inertia=1e-3)]


def _frequency_resolution(p, count, beta):
    """Relative error bound of the computed FE frequencies omega_k, and of the exact ones.

    FE: scipy.linalg.eigh(K, M) (LAPACK dsygv) is backward stable: lambda_k is exact for
    (K + E, M + F) with |E| <= n eps |K|, |F| <= n eps |M| (2-norms, n the order). To first order
    d lambda = x^T (E - lambda F) x for the M-normalised eigenvector x, so
    |d lambda| / lambda <= n eps (|K| / lambda + |M|) |x|^2, and omega = sqrt(lambda) gets half.
    On the default arm with the 0.2 kg payload that is 1.7e-8 for mode 1 (|K| / lambda_1 ~ 1e8
    after the payload's mass): below its discretisation error (1.8e-10), so 'from above' cannot
    be resolved there; 2e-9 and 8e-10 for modes 2, 3, far below theirs (3e-8, 2e-6).
    Exact: modes' brentq stops within xtol + rtol |beta| (1e-14, 1e-15), omega ~ beta^2."""
    n = p.K.shape[0]
    lam, x = p._lam[:count], p._Phi[:, :count]
    eps = np.finfo(float).eps
    fe = 0.5 * n * eps * (np.linalg.norm(p.K, 2) / lam + np.linalg.norm(p.M, 2)) * np.sum(x**2, axis=0)
    return fe + 2 * (1e-14 / beta + 1e-15)


@pytest.mark.parametrize("payload", PAYLOADS)
def test_clamped_frequencies_match_the_exact_equation(variant, payload):
    cfg = variant(**payload)
    p = plant.Plant.from_config(cfg, input="base_motion")
    fe = p.natural_frequencies()[:3]
    ex = modes.clamped_free_modes(cfg, 3)
    exact = ex.omega
    assert np.all(np.abs(fe / exact - 1) < 5e-3)
    # consistent mass (Rayleigh-Ritz): FE frequencies from above, within what the two
    # computations resolve (measured 5.5e-10 below with the 0.2 kg payload, OpenBLAS Haswell kernel)
    assert np.all(fe >= exact * (1 - _frequency_resolution(p, 3, ex.beta)))


@pytest.mark.parametrize("payload", PAYLOADS)
def test_rack_frequencies_match_the_exact_equation(variant, payload):
    cfg = variant(**payload, **UNDAMPED)
    p = plant.Plant.from_config(cfg, input="voltage")
    exact = modes.rack_natural_frequencies(cfg, 3)
    assert np.all(np.abs(p.natural_frequencies()[:3] / exact - 1) < 5e-3)
    # the state matrix itself, undamped but for the back-EMF, oscillates at those frequencies
    cfg = variant(**payload, **UNDAMPED, motor__back_emf_constant=1e-9)
    ev = np.linalg.eigvals(plant.Plant.from_config(cfg, input="voltage").A) / modes.scales(cfg).T0
    osc = np.sort(ev.imag[ev.imag > 1e-3])[:3]
    assert np.all(np.abs(osc / exact - 1) < 5e-3)
    assert np.all(np.abs(ev.real) < 1e-6 * np.abs(ev).max() + 1e-6)


def test_frequency_error_falls_with_elements(variant):
    cfg = variant()
    exact = modes.clamped_free_modes(cfg, 3).omega
    errors = np.array(
        [
            plant.Plant.from_config(cfg, input="base_motion", elements=n).natural_frequencies()[:3] / exact - 1
            for n in (2, 4, 8, 16)
        ]
    )
    assert np.all(errors[1:] < errors[:-1])
    # Hermite cubics: eigenvalue error O(h^4), so halving h divides the error by about 16
    assert np.all(errors[-2] / errors[-1] > 10)


def test_static_tip_deflection_and_slope(variant):
    cfg = variant()
    s = modes.scales(cfg)
    l, EI = s.length, s.EI
    F, M = 0.3, -0.02
    st = plant.Plant.from_config(cfg, input="base_motion").static(F, M)
    assert st["tip"] == pytest.approx(F * l**3 / (3 * EI) + M * l**2 / (2 * EI), rel=1e-6)
    assert st["tip_slope"] == pytest.approx(F * l**2 / (2 * EI) + M * l / EI, rel=1e-6)
    assert st["root_force"] == pytest.approx(F, rel=1e-6)
    assert st["root_moment"] == pytest.approx(F * l + M, rel=1e-6)
    assert st["root_strain"] == pytest.approx(cfg.beam.thickness / 2 * (F * l + M) / EI, rel=1e-6)


def test_dynamic_response_settles_on_the_static_deflection(variant):
    cfg = variant(beam__kelvin_voigt=0.05)  # heavy internal damping: settles within 3 s
    s = modes.scales(cfg)
    l, EI = s.length, s.EI
    F, M = 0.3, -0.02
    frac = 0.3  # the point output, at 30 % of the length
    t = np.arange(4000) * 1e-3
    r = plant.Plant.from_config(cfg, input="base_motion", fraction=frac).simulate(t, np.zeros_like(t), F, M)
    assert r.tip[-1] == pytest.approx(F * l**3 / (3 * EI) + M * l**2 / (2 * EI), rel=1e-6)
    assert r.tip_slope[-1] == pytest.approx(F * l**2 / (2 * EI) + M * l / EI, rel=1e-6)
    assert r.root_moment[-1] == pytest.approx(F * l + M, rel=1e-6)
    assert r.root_force[-1] == pytest.approx(F, rel=1e-6)
    assert r.root_strain[-1] == pytest.approx(cfg.beam.thickness / 2 * (F * l + M) / EI, rel=1e-6)
    assert r.wrist_force[-1] == pytest.approx(F, rel=1e-6)
    assert r.wrist_moment[-1] == pytest.approx(M, rel=1e-6)
    x = frac * l
    w = F * x**2 * (3 * l - x) / (6 * EI) + M * x**2 / (2 * EI)
    assert r.point[-1] == pytest.approx(w, rel=1e-6)


def _rigid_response(cfg, u, t):
    """Rigid beam on the rack, derived from eq. (6) with W = 0 and the motor circuit:
    m x'' + c_e x' = (K_tau/r_1) i,  L i' = u - R i - (K_b/r_1) x',  m = J_bar + rho A l + M_p.
    With L = 0 the current is algebraic and the back-EMF adds K_tau K_b/(R r_1^2) of damping.
    Returns x, v, i under a zero-order hold on u (scipy.signal.lsim)."""
    s = modes.scales(cfg)
    d = plant.drive_from_config(cfg)
    m = modes.reflected_carriage_mass(cfg) + s.rhoA * s.length + cfg.payload.mass
    L = d.inductance
    if L > 0:
        A = [[0, 1, 0], [0, -d.carriage_damping / m, d.force_per_amp / m], [0, -d.emf_per_speed / L, -d.resistance / L]]
        B = [[0], [0], [1 / L]]
        _, y, _ = lsim((A, B, np.eye(3), np.zeros((3, 1))), u, t, interp=False)
        return y[:, 0], y[:, 1], y[:, 2]
    c = d.carriage_damping + d.force_per_amp * d.emf_per_speed / d.resistance
    A = [[0, 1], [0, -c / m]]
    B = [[0], [d.force_per_amp / (d.resistance * m)]]
    _, y, _ = lsim((A, B, np.eye(2), np.zeros((2, 1))), u, t, interp=False)
    return y[:, 0], y[:, 1], (u - d.emf_per_speed * y[:, 1]) / d.resistance


@pytest.mark.parametrize("inductance", [0.0, 5e-3])
def test_stiff_beam_follows_the_rigid_rack_model(limit_variant, inductance):
    t = np.arange(2000) * 1e-3
    u = 3.0 * np.sin(2 * np.pi * 2 * t)
    errors = []
    for stiffer in (1e3, 1e4):
        cfg = limit_variant(beam__youngs_modulus=70e9 * stiffer, motor__inductance=inductance)  # beyond any material
        x, v, i = _rigid_response(cfg, u, t)
        r = plant.Plant.from_config(cfg, input="voltage").simulate(t, u)
        errors.append(
            [
                np.abs(r.base - x).max() / np.abs(x).max(),
                np.abs(r.base_velocity - v).max() / np.abs(v).max(),
                np.abs(r.current - i).max() / np.abs(i).max(),
            ]
        )
    errors = np.array(errors)
    # what is left is the beam's compliance: it falls in proportion to the stiffness
    assert np.all(errors[1] < [3e-6, 3e-5, 3e-5])
    assert np.all(errors[0] / errors[1] > 5)


def _voltage_profile(t):
    return 3.0 * np.sin(2 * np.pi * 1.3 * t) * np.exp(-t) + 0.5 * (t > 1.0)


@pytest.mark.parametrize("input", ["voltage", "base_motion"])
def test_result_does_not_depend_on_substeps(variant, input):
    cfg = variant(motor__inductance=2e-3)
    t = np.arange(1500) * 1e-3
    rng = np.random.default_rng(3)
    u = _voltage_profile(t) if input == "voltage" else 0.01 * np.sin(2 * np.pi * 2 * t)
    F, M = 0.1 * rng.standard_normal(t.size), 0.002 * rng.standard_normal(t.size)
    one = plant.Plant.from_config(cfg, input=input, substeps=1).simulate(t, u, F, M)
    many = plant.Plant.from_config(cfg, input=input, substeps=7).simulate(t, u, F, M)
    for name in one.names:
        a, b = one[name], many[name]
        assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max(), name


def test_base_motion_plant_replays_a_voltage_run(variant):
    # drive with voltage, then prescribe the carriage path it produced: the beam must respond the
    # same, up to the linear interpolation of the base between samples (O(dt^2) in position)
    cfg = variant()
    t = np.arange(3000) * 1e-3
    F = 0.1 * np.minimum(t / 0.5, 1.0)
    M = 0.005 * np.minimum(t / 0.5, 1.0)
    rv = plant.Plant.from_config(cfg, input="voltage").simulate(t, _voltage_profile(t), F, M)
    rb = plant.Plant.from_config(cfg, input="base_motion").simulate(t, rv.base, F, M)
    assert np.array_equal(rb.base, rv.base) or np.abs(rb.base - rv.base).max() < 1e-15
    for name, tol in (
        ("tip", 1e-5),
        ("point", 1e-5),
        ("tip_slope", 1e-4),
        ("root_strain", 5e-3),
        ("wrist_force", 5e-3),
    ):
        assert np.abs(rb[name] - rv[name]).max() < tol * np.abs(rv[name]).max(), name


def test_stepper_matches_simulate(variant):
    cfg = variant(motor__inductance=1e-3)
    t = np.arange(400) * 1e-3
    u = _voltage_profile(t)
    F = 0.05 * np.ones_like(t)
    for input, drive in (("voltage", u), ("base_motion", 0.02 * np.sin(2 * np.pi * 3 * t))):
        p = plant.Plant.from_config(cfg, input=input)
        r = p.simulate(t, drive, F)
        st = p.stepper(1e-3, base=drive[0] if input == "base_motion" else 0.0)
        cmd = drive if input == "voltage" else np.r_[drive[1:], drive[-1]]
        outs = [st.step(c, 0.05) for c in cmd[:-1]]
        assert np.abs(st.x - r.states[-1]).max() <= 1e-12 * np.abs(r.states).max()
        # outputs without feedthrough are the same at the instant; the others are the stepper's
        # left limits (input of the step just done) against simulate's right limits
        no_feedthrough = [name for i, name in enumerate(p.output_names) if not np.any(p.D[i])]
        assert {"tip", "base", "point"} <= set(no_feedthrough)
        for name in no_feedthrough:
            got = np.array([o[name] for o in outs])
            assert np.abs(got - r[name][1:]).max() <= 1e-12 * np.abs(r[name]).max() + 1e-18, (input, name)
        assert st.t == pytest.approx(0.399)


def test_supply_saturates_the_command(variant):
    cfg = variant()
    t = np.arange(300) * 1e-3
    p = plant.Plant.from_config(cfg, input="voltage")
    a = p.simulate(t, np.full_like(t, 100.0))
    b = p.simulate(t, np.full_like(t, cfg.motor.supply_voltage))
    assert np.array_equal(a.base, b.base)
    free = plant.Plant.from_config(cfg, input="voltage", saturate=False).simulate(t, np.full_like(t, 100.0))
    assert free.base[-1] > 3 * b.base[-1]


def test_fe_modes_match_exact_shapes_curvature_and_participation(variant):
    cfg = variant()
    p = plant.Plant.from_config(cfg, input="base_motion")
    omega, shapes, curv = p.modes(3)
    ex = modes.clamped_free_modes(cfg, 3)
    r = np.linspace(0.0, cfg.beam.length, p.elements + 1)
    assert np.abs(shapes - ex.phi(r)).max() < 1e-3 * np.abs(ex.phi(r)).max()
    # the root-curvature recovery gives the inversion's phi''(0) to better than 0.5 %
    assert np.all(np.abs(curv / ex.ddphi([0.0])[:, 0] - 1) < 5e-3)
    # FE participation r^T M phi with the same shapes
    s = modes.scales(cfg)
    full = np.zeros((2 * p.elements + 2, 3))
    full[p._act] = p._Phi[:, :3] * np.sign(p._Phi[-2, :3])
    rigid = np.zeros(2 * p.elements + 2)
    rigid[0::2] = 1.0
    gamma = rigid @ p._Mfull @ full * np.sqrt(s.mass)
    assert gamma == pytest.approx(ex.participation, rel=1e-4)


@pytest.mark.parametrize("inductance", [0.0, 5e-3])
def test_frequency_response_matches_the_exact_transfer_functions(variant, inductance):
    """FE vs the exact Laplace-domain model of flexarm.beam, within 1 % up to past the third mode."""
    cfg = variant(motor__inductance=inductance)
    for input in ("voltage", "base_motion"):
        p = plant.Plant.from_config(cfg, input=input)
        w3 = p.natural_frequencies()[2]
        f = np.r_[np.linspace(0.1, 1.2 * w3 / (2 * np.pi), 300), p.natural_frequencies()[:3] / (2 * np.pi)]
        s = 2j * np.pi * f
        fe = p.frequency_response(s)
        ex = beam.RackArm.from_config(cfg, input=input).forward_tf(s, fractions=(p.fraction,))
        pairs = [("tip", ex.tip), ("point", ex.w_at[:, 0]), ("root_strain", ex.root_strain)]
        # loads from the exact displacements: root moment EI (1 + c s) W''(0); the wrist force
        # F - M_p s^2 W_tip; with voltage input the carriage equation (6) gives the root force
        sc = modes.scales(cfg)
        col = np.eye(3)
        ss = s[:, None]
        pairs.append(
            ("root_moment", 2 * sc.EI / cfg.beam.thickness * (1 + cfg.beam.kelvin_voigt * ss) * ex.root_strain)
        )
        pairs.append(("wrist_force", col[1] - cfg.payload.mass * ss**2 * ex.tip))
        if input == "voltage":
            pairs.append(("base", ex.w_b))
            d = plant.drive_from_config(cfg)
            current = (col[0] - d.emf_per_speed * ss * ex.w_b) / (d.resistance + d.inductance * ss)
            pairs.append(
                (
                    "root_force",
                    (modes.reflected_carriage_mass(cfg) * ss**2 + d.carriage_damping * ss) * ex.w_b
                    - d.force_per_amp * current,
                )
            )
        for name, exact in pairs:
            err = np.abs(fe[name] - exact) / np.abs(exact)
            assert np.all(err < 1e-3), (input, name, err.max(axis=0))  # brief: 1 %; measured 7e-5


def test_displacement_at_any_fraction_interpolates_the_beam(variant):
    cfg = variant(beam__kelvin_voigt=0.05)
    s = modes.scales(cfg)
    l, EI, F = s.length, s.EI, 0.2
    p = plant.Plant.from_config(cfg, input="base_motion")
    t = np.arange(4000) * 1e-3
    r = p.simulate(t, np.full_like(t, 0.01), F)  # base held at 1 cm, static tip force
    for frac in (0.0, 0.137, 0.5, 0.81, 1.0):
        x = frac * l
        w = 0.01 + F * x**2 * (3 * l - x) / (6 * EI)  # cubic: Hermite elements reproduce it
        assert p.displacement_at(r.final_state, frac) == pytest.approx(w, rel=1e-6)
    assert p.displacement_at(r.states, 1.0) == pytest.approx(r.tip, rel=1e-12, abs=1e-15)


def _energy_balance(cfg, dt):
    """Mechanical energy of the voltage plant minus the work done on it, over 1 s.

    Work of zero-order-held forces is exact from the sampled displacements (force x increment);
    the back-EMF dissipation K_tau K_b/(R r_1^2) v^2 is integrated by the trapezoid rule (O(dt^2)).
    """
    d = plant.drive_from_config(cfg)
    t = np.arange(int(round(1.0 / dt)) + 1) * dt
    u = 3 * np.sin(2 * np.pi * 1.5 * t)
    F, M = 0.2 * np.sin(2 * np.pi * 4 * t), 0.01 * np.cos(2 * np.pi * 3 * t)
    p = plant.Plant.from_config(cfg, input="voltage")
    r = p.simulate(t, u, F, M)
    E = p.energy(r.states)
    work = (
        (d.force_per_amp * u / d.resistance)[:-1] * np.diff(r.base)
        + F[:-1] * np.diff(r.tip)
        + M[:-1] * np.diff(r.tip_slope)
    )
    v2 = r.base_velocity**2
    emf = d.force_per_amp * d.emf_per_speed / d.resistance * 0.5 * (v2[1:] + v2[:-1]) * dt
    return E, E - np.r_[0.0, np.cumsum(work - emf)]


def test_energy_balance_of_the_voltage_drive(variant):
    # no friction, no internal damping: the only loss is the back-EMF, positive damping
    lossless = variant(
        beam__kelvin_voigt=0.0, carriage__rack_damping=0.0, motor__rotor_friction=0.0, motor__shaft_friction=0.0
    )
    E, gap2 = _energy_balance(lossless, 2e-4)
    _, gap1 = _energy_balance(lossless, 1e-4)
    assert np.abs(gap1).max() < 1e-5 * E.max()
    assert np.abs(gap2).max() / np.abs(gap1).max() > 3  # the gap is the trapezoid's O(dt^2)
    # with internal and rack damping the arm keeps less energy than the work done on it
    E, gap = _energy_balance(variant(), 1e-4)
    assert gap[-1] < -1e-3 * E.max() and np.all(gap < 1e-5 * E.max())


@pytest.mark.parametrize("input", ["voltage", "base_motion"])
def test_undamped_beam_transfer_functions_off_the_axis(variant, input):
    """Without Kelvin-Voigt damping the root strain is the root moment over EI (no filter state):
    check it, and the tip, against the exact model on the line Re s = 20/s. The FE's third pole
    sits 9e-6 x 572 rad/s off the exact one, which costs about 5e-3/20 = 2.6e-4 relative there."""
    cfg = variant(beam__kelvin_voigt=0.0)
    p = plant.Plant.from_config(cfg, input=input)
    assert not p.has_filter
    s = 20.0 + 2j * np.pi * np.linspace(0.1, 100.0, 200)
    fe = p.frequency_response(s)
    ex = beam.RackArm.from_config(cfg, input=input).forward_tf(s)
    for name, exact in (("tip", ex.tip), ("root_strain", ex.root_strain)):
        assert np.all(np.abs(fe[name] - exact) < 1e-3 * np.abs(exact)), name


def test_stepper_reset_and_outputs_at_rest(variant):
    cfg = variant()
    st = plant.Plant.from_config(cfg, input="voltage").stepper(1e-3, base=0.02)
    rest = st.outputs()
    assert rest["base"] == pytest.approx(0.02, rel=1e-12) and rest["tip"] == pytest.approx(0.02, rel=1e-12)
    assert rest["root_strain"] == 0.0 and rest["current"] == 0.0
    first = [st.step(2.0) for _ in range(20)]
    st.reset(0.02)
    again = [st.step(2.0) for _ in range(20)]
    assert first == again and st.steps == 20
