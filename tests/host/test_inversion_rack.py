"""Model 2 (rack arm, N assumed modes): modes, lambda0 per N, zero dynamics, the exact beam's zeros."""


import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from flexarm import config
from flexarm.inversion import exact, rack
from flexarm.section import beam_section
from flexarm import paths

DEFAULT = paths.ROOT / "host" / "configs" / "default.toml"


def _cfg(variant, **payload):
    """Default config with [payload] fields changed."""
    return variant(**{f"payload__{k}": v for k, v in payload.items()})


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


@pytest.fixture(scope="module")
def bare(variant):
    return _cfg(variant, mass=0.0, inertia=0.0)


def fe_clamped_free(cfg, elements=60):
    """Independent check: Hermite-cubic finite elements of the clamped beam with the tip payload."""
    sec = beam_section(cfg.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    le = l / elements
    k = EI / le**3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                               [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]])
    m = rhoA * le / 420 * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                                    [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]])
    n = 2 * (elements + 1)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(elements):
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += k
        M[i, i] += m
    M[-2, -2] += cfg.payload.mass
    M[-1, -1] += cfg.payload.inertia
    return np.sqrt(sla.eigh(K[2:, 2:], M[2:, 2:], eigvals_only=True))


@pytest.mark.parametrize("payload", [dict(mass=0.0, inertia=0.0), dict(mass=0.05, inertia=1e-5),
                                     dict(mass=0.2, inertia=1e-3)])
@pytest.mark.parametrize("source", ["shared", "reference"])
def test_modes_are_orthogonal_and_match_finite_elements(reference_modes, variant, payload, source):
    c = _cfg(variant, **payload)
    arm = rack.rack_arm(c, 4, modes_reference=None if source == "shared" else reference_modes)
    md = arm.modes
    # orthogonality holds only with the right tip conditions (signs of the payload terms)
    assert md.mass_matrix() == pytest.approx(np.eye(4), abs=1e-10)
    assert md.stiffness_matrix() / np.outer(md.beta**2, md.beta**2) == pytest.approx(np.eye(4), abs=1e-9)
    sec = beam_section(c.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    omega = md.beta**2 * np.sqrt(EI / (rhoA * l**4))
    assert omega == pytest.approx(fe_clamped_free(c)[:4], rel=2e-5)


def test_bare_modes_solve_the_textbook_frequency_equation(reference_modes):
    md = reference_modes(3, 0.0, 0.0)
    textbook = [brentq(lambda b: 1 + np.cos(b) * np.cosh(b), a, a + 3) for a in (1.0, 4.0, 7.0)]
    assert md.beta == pytest.approx(textbook, rel=1e-12)


def test_default_first_mode_matches_design(cfg, bare):
    for c, hz in ((bare, 6.6), (cfg, 3.0)):
        sec = beam_section(c.beam)
        EI, rhoA, l = sec.EI, sec.rhoA, sec.length
        f1 = rack.rack_arm(c, 1).modes.beta[0] ** 2 * np.sqrt(EI / (rhoA * l**4)) / (2 * np.pi)
        assert f1 == pytest.approx(hz, abs=0.05)


def test_lambda0_of_the_bare_beam_falls_with_modes_as_design_measured(bare):
    """docs/design.md#truncated-models-misstate-lambda0: 0.74, 0.42, 0.28 with 1, 2, 3 modes."""
    l0 = [rack.lambda0(rack.rack_arm(bare, n)) for n in (1, 2, 3, 4, 8)]
    assert l0[:3] == pytest.approx([0.74, 0.42, 0.28], abs=0.005)
    assert all(a > b for a, b in zip(l0, l0[1:]))


def test_one_mode_lambda0_is_where_m1_equals_b1_phi1(cfg):
    """N = 1: the zero dynamics (m1 - b1 phi1(lam)) q'' + k1 q = 0 loses stability at m1 = b1 phi1."""
    arm = rack.rack_arm(cfg, 1)
    m1, b1 = arm.M[1, 1], arm.M[1, 0]
    closed_form = brentq(lambda lam: m1 - b1 * arm.modes.phi(lam)[0], 0.05, 1.0, xtol=1e-13)
    assert rack.lambda0(arm) == pytest.approx(closed_form, abs=1e-8)


@pytest.mark.parametrize("n, lam", [(1, 0.5), (2, 0.3), (3, 0.2), (4, 0.6)])
def test_zero_dynamics_eigenvalues_are_the_transmission_zeros(cfg, n, lam):
    """(M_q - b phi^T) s^2 + D_q s + K_q = 0 against the Rosenbrock pencil of the whole model."""
    arm = rack.rack_arm(cfg, n)
    zd = rack.zero_dynamics_eigenvalues(arm, lam)
    tz = rack.transmission_zeros(arm, lam)
    assert zd.size == tz.size == 2 * n
    gap = np.abs(zd[:, None] - tz[None, :]) / np.abs(zd)[:, None]
    assert np.all(gap.min(axis=1) < 1e-7) and np.all(gap.min(axis=0) < 1e-7)
    stable = rack.zero_dynamics_stable(arm, lam)
    assert stable == (lam < rack.lambda0(arm))
    assert stable == bool(np.all(zd.real < 0))


def test_bare_tip_zeros_are_the_closed_form_ones(bare):
    """tip/base = (cos b + cosh b)/(1 + cos b cosh b): real zeros at |beta| = (pi/2 + k pi) sqrt 2."""
    sec = beam_section(bare.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    T0 = np.sqrt(rhoA * l**4 / EI)
    z = exact.point_zeros(bare, 1.0, "real", beta_max=12.0)
    beta = np.sqrt(z * T0)
    assert beta == pytest.approx((np.pi / 2 + np.pi * np.arange(3)) * np.sqrt(2), rel=1e-9)
    assert exact.point_zeros(bare, 1.0, "imaginary", beta_max=12.0).size == 0


@pytest.mark.parametrize("lam", [0.3, 0.6, 1.0])
def test_many_mode_zeros_converge_to_the_exact_ones(cfg, lam):
    """Undamped 20-mode model: its first real zero and lowest imaginary zero approach the exact beam's."""
    d = cfg.to_dict()
    d["beam"]["kelvin_voigt"] = 0.0
    c = config.validate(d)
    z = rack.transmission_zeros(rack.rack_arm(c, 20), lam)
    real = np.sort(z.real[(np.abs(z.imag) < 1e-6 * np.abs(z)) & (z.real > 0)])
    ex_real = exact.point_zeros(c, lam, "real")
    assert real[0] == pytest.approx(ex_real[0], rel=1e-3)
    imag = np.sort(z.imag[(np.abs(z.real) < 1e-6 * np.abs(z)) & (z.imag > 0)])
    ex_imag = exact.point_zeros(c, lam, "imaginary")
    if ex_imag.size:
        assert imag[0] == pytest.approx(ex_imag[0], rel=1e-3)


def test_exact_beam_has_a_real_zero_at_every_lambda_that_truncation_hides(cfg, bare):
    for c in (bare, cfg):
        for lam in (0.15, 0.3, 0.6, 0.9):
            assert exact.point_zeros(c, lam, "real", beta_max=40.0).size >= 1
        # the 2-mode model at lambda = 0.3 (< its lambda0) has no real zero
        assert rack.zero_dynamics_stable(rack.rack_arm(c, 2), 0.3)


@pytest.mark.parametrize("payload", [dict(mass=0.0, inertia=0.0), dict(mass=0.05, inertia=1e-5)])
def test_flexarm_modes_and_our_own_frequency_equation_give_the_same_model(reference_modes, variant, payload):
    c = _cfg(variant, **payload)
    shared, private = rack.rack_arm(c, 6), rack.rack_arm(c, 6, modes_reference=reference_modes)
    for name in ("M", "K", "D", "Gw", "cy", "strain"):
        a, b = getattr(shared, name), getattr(private, name)
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b)), name


@pytest.mark.parametrize("lam", [0.3, 0.6, 1.0])
def test_exact_zeros_are_zeros_of_beams_voltage_transfer_function(cfg, lam):
    """flexarm.beam's y_lam(s)/u(s) (with motor and carriage) changes sign across our real zero."""
    from flexarm import beam
    d = cfg.to_dict()
    d["beam"]["kelvin_voigt"] = 0.0
    c = config.validate(d)
    z = exact.point_zeros(c, lam, "real")[0]
    s = z * np.array([0.99, 1.0 - 1e-9, 1.0 + 1e-9, 1.01])
    g = beam.RackArm.from_config(c, input="voltage").forward_tf(s, fractions=(lam,)).w_at[:, 0, 0]
    assert np.all(np.abs(g.imag) <= 1e-9 * np.abs(g[0]))
    g = g.real
    assert np.sign(g[0]) == np.sign(g[1]) != np.sign(g[2]) == np.sign(g[3])
    assert np.abs(g[1]) < 1e-6 * np.abs(g[0])


def test_a_payload_pushes_lambda0_toward_the_tip(variant):
    """De Luca: adding a payload raises lambda0 (here for the one- and two-mode models)."""
    for n in (1, 2):
        l0 = [rack.lambda0(rack.rack_arm(_cfg(variant, mass=m, inertia=0.0), n)) for m in (0.0, 0.02, 0.05, 0.1)]
        assert all(a < b for a, b in zip(l0, l0[1:])), (n, l0)
