"""flexarm.modes: exact frequency equations and mass-normalised mode shapes.

References are independent of the code under test: classical cantilever roots, closed-form
limits (heavy payload, guided-free beam), orthogonality by a separate quadrature.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from flexarm import modes


def test_bare_cantilever_roots_are_the_classical_ones(variant):
    cfg = variant(payload__mass=0.0, payload__inertia=0.0)
    m = modes.clamped_free_modes(cfg, 10)
    # classical clamped-free roots of 1 + cos b cosh b = 0 (e.g. Blevins, Table 8-1)
    assert m.beta[:4] == pytest.approx([1.87510407, 4.69409113, 7.85475744, 10.99554073], abs=1e-8)
    # for large k the roots approach (2k - 1) pi / 2 within ~2 exp(-beta)
    k = np.arange(5, 11)
    assert np.all(np.abs(m.beta[4:] - (2 * k - 1) * np.pi / 2) < 3 * np.exp(-m.beta[4:]))
    s = modes.scales(cfg)
    assert m.omega == pytest.approx(m.beta**2 * np.sqrt(s.EI / (s.rhoA * s.length**4)), rel=1e-12)


@pytest.mark.parametrize("mu, j", [(0.0, 0.0), (0.93, 7.4e-4), (0.2, 0.05), (3.0, 0.5)])
def test_closed_form_and_bounded_determinant_share_their_roots(mu, j):
    closed = modes._roots(lambda b: modes.frequency_equation_clamped(b, mu, j), 8)
    det = modes._roots(lambda b: modes.frequency_determinant(b, mu, j), 8)
    assert det == pytest.approx(closed, rel=1e-10)


def test_heavy_payload_limits(limit_variant):
    # Rayleigh with the beam's 33/140 effective mass: omega1^2 = 3 EI / ((M_p + 33/140 rho A l) l^3)
    cfg = limit_variant(payload__mass=5.4, payload__inertia=0.0)  # mu = 100, beyond the wrist sensor
    s = modes.scales(cfg)
    m = modes.clamped_free_modes(cfg, 3)
    rayleigh = np.sqrt(3 * s.EI / ((cfg.payload.mass + 33 / 140 * s.rhoA * s.length) * s.length**3))
    assert m.omega[0] == pytest.approx(rayleigh, rel=1e-4)
    # a payload that does not move pins the tip: clamped-pinned roots tan b = tanh b
    big = modes._roots(lambda b: modes.frequency_equation_clamped(b, 1e5, 0.0), 3)
    pinned = [brentq(lambda b: np.tan(b) - np.tanh(b), (k + 0.01) * np.pi, (k + 0.25) * np.pi) for k in (1, 2)]
    assert big[1:] == pytest.approx(pinned, rel=1e-6)


def test_rack_system_limits(variant):
    # a carriage of huge mass is a clamp
    heavy = variant(carriage__mass=1e7)
    assert modes.rack_natural_frequencies(heavy, 4) == pytest.approx(modes.clamped_free_modes(heavy, 4).omega, rel=1e-6)
    # a weightless carriage with a bare beam: guided-free beam, tan b + tanh b = 0
    light = variant(
        carriage__mass=1e-9, motor__rotor_inertia=0.0, motor__shaft_inertia=0.0, payload__mass=0.0, payload__inertia=0.0
    )
    s = modes.scales(light)
    guided = [brentq(lambda b: np.tan(b) + np.tanh(b), (k + 0.51) * np.pi, (k + 0.99) * np.pi) for k in range(3)]
    assert modes.rack_natural_frequencies(light, 3) * s.T0 == pytest.approx(np.square(guided), rel=1e-6)
    # the carriage stiffens nothing but moves the root: rack frequencies lie above the clamped ones
    cfg = variant()
    assert np.all(modes.rack_natural_frequencies(cfg, 5) > modes.clamped_free_modes(cfg, 5).omega)


def _modal_mass_matrix(m, cfg, with_carriage=False):
    s = m.scales
    r = np.linspace(0.0, s.length, 20001)
    phi = m.phi(r)
    w = np.full(r.size, r[1] - r[0])
    w[0] = w[-1] = w[1] / 2  # trapezoid weights
    G = s.rhoA * (phi * w) @ phi.T
    tip = phi[:, -1]
    slope = m.dphi([s.length])[:, 0]
    G += cfg.payload.mass * np.outer(tip, tip) + cfg.payload.inertia * np.outer(slope, slope)
    if with_carriage:
        G += modes.reflected_carriage_mass(cfg) * np.outer(phi[:, 0], phi[:, 0])
    return G


@pytest.mark.parametrize("payload", [(0.05, 1e-5), (0.02, 2e-4), (0.0, 0.0)])
def test_modes_are_mass_orthonormal_up_to_k10(variant, payload):
    cfg = variant(payload__mass=payload[0], payload__inertia=payload[1])
    m = modes.clamped_free_modes(cfg, 10)
    G = _modal_mass_matrix(m, cfg)
    assert np.abs(G - np.eye(10)).max() < 1e-6  # trapezoid error with 20001 points
    r = modes.rack_modes(cfg, 6)
    assert np.abs(_modal_mass_matrix(r, cfg, with_carriage=True) - np.eye(6)).max() < 1e-6


def test_shapes_satisfy_the_boundary_conditions_and_the_beam_equation(variant):
    cfg = variant()
    s = modes.scales(cfg)
    m = modes.clamped_free_modes(cfg, 10)
    l, EI, w2 = s.length, s.EI, m.omega**2
    scale = np.abs(m.phi(np.linspace(0, l, 101))).max(axis=1)
    assert np.all(np.abs(m.phi([0.0])[:, 0]) < 1e-12 * scale)
    assert np.all(np.abs(m.dphi([0.0])[:, 0]) * l < 1e-12 * scale * m.beta)
    k1, k2, k3 = (m.beta[:, None] / l) ** np.arange(1, 4)[:, None, None]  # derivative scales
    amp = scale[:, None]

    def close(a, b, tol):
        return np.all(np.abs(a - b) <= tol)

    # eq. (4), (5) in free vibration: EI phi''(l) = w^2 J_p phi'(l), EI phi'''(l) = -w^2 M_p phi(l)
    assert close(EI * m.ddphi([l]), w2[:, None] * cfg.payload.inertia * m.dphi([l]), 1e-9 * EI * k2 * amp)
    assert close(EI * m.dddphi([l]), -w2[:, None] * cfg.payload.mass * m.phi([l]), 1e-9 * EI * k3 * amp)
    # eq. (1): EI phi'''' = rho A w^2 phi, with phi'''' from a central difference of phi'''
    r = np.linspace(0.05, 0.45, 9)
    d = 1e-6
    d4 = (m.dddphi(r + d) - m.dddphi(r - d)) / (2 * d)
    assert close(EI * d4, s.rhoA * w2[:, None] * m.phi(r), 1e-6 * EI * k1 * k3 * amp)
    # phi' and phi'' are the derivatives of phi
    assert close((m.phi(r + d) - m.phi(r - d)) / (2 * d), m.dphi(r), 1e-6 * k1 * amp)
    assert close((m.dphi(r + d) - m.dphi(r - d)) / (2 * d), m.ddphi(r), 1e-6 * k2 * amp)


def test_participation_factors(variant):
    cfg = variant()
    s = modes.scales(cfg)
    m = modes.clamped_free_modes(cfg, 10)
    r = np.linspace(0, s.length, 20001)
    phi = m.phi(r)
    gamma = s.rhoA * np.trapezoid(phi, r, axis=1) + cfg.payload.mass * phi[:, -1]
    assert m.participation == pytest.approx(gamma, rel=1e-6, abs=1e-9)
    # completeness: the effective modal masses sum to the whole moving mass, from below
    total = s.rhoA * s.length + cfg.payload.mass
    partial = np.cumsum(m.participation**2)
    assert np.all(np.diff(partial) > 0) and partial[-1] < total
    assert total - partial[-1] < 0.5 * (total - partial[4])
    # flexible modes of the free rack system carry no momentum (orthogonal to the rigid mode)
    assert np.abs(modes.rack_modes(cfg, 6).participation).max() < 1e-9


def test_moment_participation_balances_the_root_moment(variant):
    cfg = variant(payload__mass=0.05, payload__inertia=2e-4)
    s = modes.scales(cfg)
    m = modes.clamped_free_modes(cfg, 8)
    r = np.linspace(0, s.length, 20001)
    phi = m.phi(r)
    first = (
        s.rhoA * np.trapezoid(r * phi, r, axis=1)
        + cfg.payload.mass * s.length * phi[:, -1]
        + cfg.payload.inertia * m.dphi([s.length])[:, 0]
    )
    assert m.moment_participation == pytest.approx(first, rel=1e-6, abs=1e-9)
    # free vibration: the root bending moment is the moment of the inertia loads about the root
    assert s.EI * m.ddphi([0.0])[:, 0] == pytest.approx(m.omega**2 * m.moment_participation, rel=1e-8)
