"""Exact natural frequencies and mode shapes of the beam of Sasaki & Inooka's arm .

Two systems, both the undamped Euler-Bernoulli beam of eq. (1) with the tip payload of
eq. (4), (5) (mass M_p, rotary inertia J_p):

* clamped-free: the base held still (eq. 2, 3). These are the modes of the arm under
  prescribed base motion and the assumed modes of the lambda-output model.
* rack: the base is the carriage of eq. (6), free on the rack, with the motor's rotor and
  shaft reflected into one mass  J_bar = M_0 + J_m1/r_1^2 + J_m2/r_2^2  at the root and the
  root slope held by the carriage. Back-EMF and friction are velocity terms (damping), so
  they do not enter the natural frequencies; the rigid-body mode at 0 rad/s is left out.

Inside everything is nondimensional: x = r/l, phi_bar = phi * sqrt(rho A l), time in units of
T0 = sqrt(rho A l^4 / EI), so that omega * T0 = beta^2; mu = M_p/(rho A l), j = J_p/(rho A l^3),
m0 = J_bar/(rho A l). The public functions take a config and return SI values.

The shapes are written in the bounded basis  cos(beta x), sin(beta x), exp(-beta x),
exp(beta (x - 1)),  whose values and derivatives are all O(1) on [0, 1], so modes up to k ~ 10
(beta ~ 30, cosh beta ~ 1e13) keep full precision where the textbook cos/cosh form cancels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .section import beam_section

__all__ = [
    "BeamScales",
    "reflected_carriage_mass",
    "scales",
    "frequency_equation_clamped",
    "frequency_determinant",
    "Modes",
    "clamped_free_modes",
    "rack_modes",
    "rack_natural_frequencies",
]

# Gauss-Legendre nodes on [0, 1]: exact for the modal integrals to double precision for k <= 10.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(256)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


@dataclass(frozen=True)
class BeamScales:
    """Nondimensional groups of the rack arm (Sasaki & Inooka eq. 15, re-derived), with the SI scales."""

    length: float  # l [m]
    EI: float  # bending stiffness [N m^2]
    rhoA: float  # mass per length [kg/m]
    T0: float  # time scale sqrt(rho A l^4 / EI) [s]
    mu: float  # M_p / (rho A l)
    j: float  # J_p / (rho A l^3)
    m0: float  # J_bar / (rho A l), carriage + reflected motor inertia
    eta_c: float  # Kelvin-Voigt c / T0
    half_thickness: float  # distance of the strain gauge from the neutral axis [m]

    @property
    def mass(self) -> float:
        """Mass scale rho A l [kg]."""
        return self.rhoA * self.length

    @property
    def force(self) -> float:
        """Force scale EI / l^2 [N]."""
        return self.EI / self.length**2


def reflected_carriage_mass(cfg) -> float:
    """J_bar = M_0 + J_m1/r_1^2 + J_m2/r_2^2 [kg]: carriage plus motor inertias seen at the rack.

    Sasaki & Inooka write M_0 l^2 in J_bar; the dimensionally consistent form is this one
    (docs/design.md#derive-dont-transcribe).
    """
    m = cfg.motor
    return cfg.carriage.mass + m.rotor_inertia / cfg.carriage.pinion_radius**2 + m.shaft_inertia / m.shaft_radius**2


def scales(cfg) -> BeamScales:
    """Nondimensional groups of a rack_arm config."""
    b = cfg.beam
    sec = beam_section(b)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    T0 = np.sqrt(rhoA * l**4 / EI)
    return BeamScales(
        length=l,
        EI=EI,
        rhoA=rhoA,
        T0=float(T0),
        mu=cfg.payload.mass / (rhoA * l),
        j=cfg.payload.inertia / (rhoA * l**3),
        m0=reflected_carriage_mass(cfg) / (rhoA * l),
        eta_c=b.kelvin_voigt / float(T0),
        half_thickness=b.thickness / 2.0,
    )


# ---------------------------------------------------------------------------------------------
# Bounded basis and boundary conditions (nondimensional).


def _basis(beta, x, n):
    """n-th x-derivative of the four basis functions, divided by beta^n; shape (..., 4)."""
    x = np.asarray(x, dtype=float)
    bx = beta * x
    return np.stack(
        [np.cos(bx + n * np.pi / 2), np.sin(bx + n * np.pi / 2), (-1.0) ** n * np.exp(-bx), np.exp(beta * (x - 1.0))],
        axis=-1,
    )


def _tip_rows(beta, mu, j):
    """Tip conditions of Sasaki & Inooka eq. (4), (5), free vibration (F = M = 0), divided by beta^2, beta^3.

    eq. (4): J_p W_tt'(l) = -EI W''(l)   ->  phi''(1) = j beta^4 phi'(1)
    eq. (5): M_p W_tt(l)  =  EI W'''(l)  ->  phi'''(1) = -mu beta^4 phi(1)
    """
    return np.array(
        [
            _basis(beta, 1.0, 2) - j * beta**3 * _basis(beta, 1.0, 1),
            _basis(beta, 1.0, 3) + mu * beta * _basis(beta, 1.0, 0),
        ]
    )


def _clamped_rows(beta):
    """Sasaki & Inooka eq. (2), (3): no deflection and no slope at the root."""
    return np.array([_basis(beta, 0.0, 0), _basis(beta, 0.0, 1)])


def _carriage_rows(beta, m0):
    """Root held in slope by the carriage, which translates (Sasaki & Inooka eq. 3 and 6, free vibration).

    eq. (6) with u = 0 and no damping: J_bar W_tt(0) = -EI W'''(0)  ->  phi'''(0) = m0 beta^4 phi(0).
    """
    return np.array([_basis(beta, 0.0, 1), _basis(beta, 0.0, 3) - m0 * beta * _basis(beta, 0.0, 0)])


def _boundary_matrix(beta, mu, j, m0):
    root = _clamped_rows(beta) if m0 is None else _carriage_rows(beta, m0)
    return np.vstack([root, _tip_rows(beta, mu, j)])


def frequency_equation_clamped(beta, mu, j):
    """Frequency equation of the clamped-free beam with tip mass and inertia, divided by cosh(beta).

    Derived from eq. (2)-(5) with phi = A(cos - cosh) + B(sin - sinh):
      1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) - j b^3 (sin b cosh b + cos b sinh b)
        + mu j b^4 (1 - cos b cosh b) = 0.
    Dividing by cosh keeps it finite for large beta.
    """
    beta = np.asarray(beta, dtype=float)
    c, s, th, sech = np.cos(beta), np.sin(beta), np.tanh(beta), 1.0 / np.cosh(beta)
    return sech + c + mu * beta * (c * th - s) - j * beta**3 * (s + c * th) + mu * j * beta**4 * (sech - c)


def frequency_determinant(beta, mu, j, m0=None):
    """Determinant of the boundary conditions in the bounded basis (clamped root if m0 is None).

    With m0 it is the frequency equation of the whole rack system: the denominator Delta of the
    Sasaki & Inooka's eq. (17)-(19) at zero damping, in a basis where it cannot overflow.
    """
    return float(np.linalg.det(_boundary_matrix(float(beta), mu, j, m0)))


def _roots(fun, n, start=0.01, step=0.02):
    """First n positive roots of fun by a sign scan and Brent's method."""
    roots: list[float] = []
    b0, f0 = start, fun(start)
    while len(roots) < n:
        b1 = b0 + step
        f1 = fun(b1)
        if f0 == 0.0:
            roots.append(b0)
        elif f0 * f1 < 0.0:
            roots.append(brentq(fun, b0, b1, xtol=1e-14, rtol=1e-15))
        b0, f0 = b1, f1
        if b0 > 50.0 + 4.0 * n:  # pragma: no cover - would mean a bug in the equations
            raise RuntimeError("frequency scan found too few roots")
    return np.array(roots[:n])


def _null_vector(beta, mu, j, m0):
    """Coefficients of the mode in the bounded basis (unit norm, sign: positive tip deflection)."""
    _, _, vt = np.linalg.svd(_boundary_matrix(beta, mu, j, m0))
    a = vt[-1]
    tip = _basis(beta, 1.0, 0) @ a
    return a if tip >= 0 else -a


# ---------------------------------------------------------------------------------------------
# Public API.


@dataclass(frozen=True)
class Modes:
    """Mass-normalised modes (SI). phi(r), dphi(r), ddphi(r) return arrays of shape (n, len(r)).

    Normalisation: int rho A phi_k phi_m dr + M_p phi_k(l) phi_m(l) + J_p phi_k'(l) phi_m'(l)
    (+ J_bar phi_k(0) phi_m(0) for the rack system) = delta_km [kg]; phi is in 1/sqrt(kg).
    `participation` [sqrt(kg)]: int rho A phi dr + M_p phi(l) (+ J_bar phi(0)): the modal force per
    unit base acceleration of the clamped system. The payload inertia J_p does not appear: a
    translation of the base does not rotate the tip.
    `moment_participation` [m sqrt(kg)]: int rho A r phi dr + M_p l phi(l) + J_p phi'(l), the moment
    of the mode's inertia about the root; in free vibration EI phi''(0) = omega^2 times it.
    """

    beta: np.ndarray
    omega: np.ndarray  # rad/s
    participation: np.ndarray  # sqrt(kg)
    moment_participation: np.ndarray  # m sqrt(kg)
    scales: BeamScales
    _coef: np.ndarray  # (n, 4) bounded-basis coefficients of phi_bar

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def _shape(self, r, order):
        s = self.scales
        x = np.atleast_1d(np.asarray(r, dtype=float)) / s.length
        out = np.stack(
            [self.beta[k] ** order * (_basis(self.beta[k], x, order) @ self._coef[k]) for k in range(len(self.beta))]
        )
        return out / np.sqrt(s.mass) / s.length**order

    def phi(self, r):
        """Mode shapes at positions r [m]: deflection per unit modal coordinate [1/sqrt(kg)]."""
        return self._shape(r, 0)

    def dphi(self, r):
        """Slopes d phi/dr [1/(m sqrt(kg))]."""
        return self._shape(r, 1)

    def ddphi(self, r):
        """Curvatures d^2 phi/dr^2 [1/(m^2 sqrt(kg))]; times EI: bending moment per modal coordinate."""
        return self._shape(r, 2)

    def dddphi(self, r):
        """Third derivatives [1/(m^3 sqrt(kg))]; minus EI times it: shear force per modal coordinate."""
        return self._shape(r, 3)


def _modes(beta, s: BeamScales, m0):
    coef = []
    part = []
    mpart = []
    for b in beta:
        a = _null_vector(b, s.mu, s.j, m0)
        val = _basis(b, _GL_X, 0) @ a
        tip = _basis(b, 1.0, 0) @ a
        slope = b * (_basis(b, 1.0, 1) @ a)
        root = _basis(b, 0.0, 0) @ a
        mass = _GL_W @ val**2 + s.mu * tip**2 + s.j * slope**2 + (0.0 if m0 is None else m0 * root**2)
        a = a / np.sqrt(mass)
        coef.append(a)
        gamma = (_GL_W @ val + s.mu * tip + (0.0 if m0 is None else m0 * root)) / np.sqrt(mass)
        part.append(gamma * np.sqrt(s.mass))
        first = (_GL_W @ (_GL_X * val) + s.mu * tip + s.j * slope) / np.sqrt(mass)
        mpart.append(first * np.sqrt(s.mass) * s.length)
    return Modes(
        beta=np.asarray(beta),
        omega=np.asarray(beta) ** 2 / s.T0,
        participation=np.array(part),
        moment_participation=np.array(mpart),
        scales=s,
        _coef=np.array(coef),
    )


def clamped_free_modes(cfg, n: int) -> Modes:
    """First n modes of the beam clamped at a fixed base, with the tip payload (SI)."""
    s = scales(cfg)
    beta = _roots(lambda b: frequency_equation_clamped(b, s.mu, s.j), n)
    return _modes(beta, s, None)


def rack_modes(cfg, n: int) -> Modes:
    """First n flexible modes of the whole rack system (carriage free on the rack, no damping)."""
    s = scales(cfg)
    beta = _roots(lambda b: frequency_determinant(b, s.mu, s.j, s.m0), n)
    return _modes(beta, s, s.m0)


def rack_natural_frequencies(cfg, n: int) -> np.ndarray:
    """First n nonzero natural frequencies [rad/s] of the rack system (rigid-body mode left out)."""
    s = scales(cfg)
    return _roots(lambda b: frequency_determinant(b, s.mu, s.j, s.m0), n) ** 2 / s.T0
