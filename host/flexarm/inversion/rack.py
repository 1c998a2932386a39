"""Model 2, the rack arm: carriage position x_b plus N assumed modes of the clamped-free beam.

q = [x_b, q_1 .. q_N] (m), absolute lateral position of the point r: x_b + sum phi_i(r/l) q_i.
Mode shapes are the exact ones of the clamped-free beam with the tip payload's mass and inertia,
so the modal block of the inertia matrix is diagonal. Lagrange's equations give the linear model

    [m_x  b^T] [x_b'']   [d_x  0  ] [x_b']   [0  0  ] [x_b]   [1]       [1      0     ]
    [b    M_q] [q''  ] + [0    D_q] [q'  ] + [0  K_q] [q  ] = [0] f  +  [phi(1) phi'(l)] [F_tip, M_tip]

with m_x = M_0 + J_m1/r_1^2 + J_m2/r_2^2 + rho A l + M_p (reflected rotor and shaft inertia),
b_i = rho A l int phi_i + M_p phi_i(1), M_q = rho A l I, K_q = EI/l^3 diag(beta_i^4),
D_q = c K_q (Kelvin-Voigt), d_x = c_s + (eps_1/r_1^2 + eps_2/r_2^2). f is the electromagnetic
force of the motor on the rack, f = K_tau (u - K_b x_b'/r_1) / (R r_1): the back-EMF is a drive
term (the firmware compensates it in drive()) and the plant side adds it as damping.
Output y = x_b + phi(lambda)^T q.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..section import beam_section

__all__ = [
    "gauss",
    "QuadratureMatrices",
    "SharedModes",
    "clamped_free_modes",
    "ModalRackArm",
    "PAYLOAD_MODELS",
    "rack_arm",
    "zero_dynamics_matrices",
    "zero_dynamics_stiffness_ratios",
    "zero_dynamics_eigenvalues",
    "zero_dynamics_stable",
    "lambda0",
    "transmission_zeros",
]

_GAUSS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def gauss(n=240):
    """Gauss-Legendre nodes and weights on [0, 1] (cached: computing them costs an eigensolve)."""
    if n not in _GAUSS:
        x, w = np.polynomial.legendre.leggauss(n)
        _GAUSS[n] = (0.5 * (x + 1), 0.5 * w)
    return _GAUSS[n]


class QuadratureMatrices:
    """Modal integrals by Gauss quadrature over the beam, for any class with `phi(xi, k)`,
    `mu`, `j` and the nodes `_xg`, `_wg`."""

    mu: float  # payload mass / (rho A l)
    j: float  # payload inertia / (rho A l^3)
    _xg: np.ndarray  # Gauss nodes on [0, 1]
    _wg: np.ndarray  # and their weights

    def phi(self, xi, k=0):
        """phi_i^(k)(xi) in xi-derivatives; shape xi.shape + (n,)."""
        raise NotImplementedError

    def integral(self):
        """int_0^1 phi_i d xi."""
        return self._wg @ self.phi(self._xg)

    def beam_mass_matrix(self):
        """int phi_i phi_j over the beam alone (the payload left out)."""
        P = self.phi(self._xg)
        return (P.T * self._wg) @ P

    def mass_matrix(self):
        """int phi_i phi_j + mu phi_i(1) phi_j(1) + j phi_i'(1) phi_j'(1) (identity for exact modes)."""
        P, t, d = self.phi(self._xg), self.phi(1.0), self.phi(1.0, 1)
        return (P.T * self._wg) @ P + self.mu * np.outer(t, t) + self.j * np.outer(d, d)

    def stiffness_matrix(self):
        """int phi_i'' phi_j'' (diag(beta^4) for exact modes)."""
        P2 = self.phi(self._xg, 2)
        return (P2.T * self._wg) @ P2


class SharedModes(QuadratureMatrices):
    """flexarm.modes' clamped-free modes in this module's convention: xi = r/l, xi-derivatives,
    modal mass rho A l (phi_here = phi_modes * sqrt(rho A l)), tip value positive."""

    def __init__(self, m, rhoA, l, mu, j):
        self._m, self._scale, self._l = m, np.sqrt(rhoA * l), l
        self.mu, self.j = mu, j
        self.beta = np.asarray(m.beta)
        self._xg, self._wg = gauss()
        tip = m.phi(np.array([l]))[:, 0]
        self._sign = np.where(tip >= 0, 1.0, -1.0)

    def phi(self, xi, k=0):
        fn = (self._m.phi, self._m.dphi, self._m.ddphi, self._m.dddphi)[k]
        xi = np.asarray(xi, dtype=float)
        vals = fn(np.atleast_1d(xi) * self._l) * (self._scale * self._l**k) * self._sign[:, None]
        return vals.T.reshape(xi.shape + (self.beta.size,))


_MODE_CACHE: dict = {}


def clamped_free_modes(cfg, n, reference=None):
    """The first n exact modes of the config's beam with its payload, from flexarm.modes; or, for
    a cross-check, from `reference(n, mu, j)` (a class like SharedModes in xi = r/l: the tests'
    own solution of the frequency equation). Cached per (beam and payload, n, reference)."""
    sec = beam_section(cfg.beam)
    rhoA, l = sec.rhoA, sec.length
    mu = cfg.payload.mass / (rhoA * l)
    j = cfg.payload.inertia / (rhoA * l**3)
    key = (tuple(sorted(cfg.beam.to_dict().items())), mu, j, int(n), reference)
    if key not in _MODE_CACHE:
        if reference is not None:
            _MODE_CACHE[key] = reference(int(n), mu, j)
        else:
            from .. import modes

            _MODE_CACHE[key] = SharedModes(modes.clamped_free_modes(cfg, int(n)), rhoA, l, mu, j)
    return _MODE_CACHE[key]


@dataclass(frozen=True)
class ModalRackArm:
    """Matrices of the N-mode model (SI). Coordinates q = [x_b, q_1..q_N]."""

    M: np.ndarray  # inertia (n x n)
    D: np.ndarray  # damping
    K: np.ndarray  # stiffness
    G: np.ndarray  # input of f (n x 1)
    Gw: np.ndarray  # input of w = [F_tip, M_tip] (n x 2)
    cy: np.ndarray  # output row for y at lambda (n)
    strain: np.ndarray  # root surface strain per coordinate (n)
    back_emf: float  # K_tau K_b / (R r1^2): damping the drive adds on x_b' (N s/m)
    volts_to_force: float  # K_tau / (R r1)
    lam: float
    modes: QuadratureMatrices
    length: float

    @property
    def n(self):
        return self.M.shape[0]

    # general-form interface (linear model)
    def inertia(self, q):
        return self.M

    def bias(self, q, qd):
        return self.K @ q + self.D @ qd

    def input_matrix(self, q):
        return self.G

    def output(self, q):
        return np.array([self.cy @ q])

    def output_jacobian(self, q):
        return self.cy[None, :]

    def output_curvature(self, q, qd):
        return np.zeros(1)

    def point(self, lam):
        """Output row of the point at fraction lam."""
        return np.r_[1.0, self.modes.phi(lam)]

    def state_space(self, with_drive=False):
        """Continuous (A, B, E) for x = [q; q']; with_drive: input is volts, back-EMF included."""
        n = self.n
        Minv = np.linalg.inv(self.M)
        D = self.D.copy()
        G = self.G
        if with_drive:
            D[0, 0] += self.back_emf
            G = self.G * self.volts_to_force
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ D]])
        B = np.r_[np.zeros((n, 1)), Minv @ G]
        E = np.r_[np.zeros((n, 2)), Minv @ self.Gw]
        return A, B, E


PAYLOAD_MODELS = ("modes", "lumped", "wrist")


def _bare(cfg):
    """The same config without payload (for the bare beam's modes)."""
    from .. import config as config_mod

    d = cfg.to_dict()
    d["payload"] = {"mass": 0.0, "inertia": 0.0}
    return config_mod.validate(d, cfg.path)


def rack_arm(cfg, n_modes=None, lam=None, modes_reference=None, payload="modes"):
    """Model 2 from a rack_arm config (n_modes defaults to loop.modes, lam to loop.lambda).

    payload: "modes" - exact modes of the beam with its payload, payload in the inertia, loads
    w = the environment's tip force and moment; "lumped" - modes of the bare beam, payload
    lumped into the inertia, same loads; "wrist" - bare beam only, loads w = the wrench the payload
    exerts on the beam tip (what a wrist force/torque sensor between them reads), so the payload's
    inertia reaches the model through the measured w and must not be counted twice.
    """
    if payload not in PAYLOAD_MODELS:
        raise ValueError(f"payload must be one of {PAYLOAD_MODELS}, not {payload!r}")
    N = int(cfg.loop.modes if n_modes is None else n_modes)
    lam = float(cfg.loop["lambda"] if lam is None else lam)
    sec = beam_section(cfg.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    md = clamped_free_modes(cfg if payload == "modes" else _bare(cfg), N, modes_reference)
    c, m = cfg.carriage, cfg.motor
    Mp, Jp = (0.0, 0.0) if payload == "wrist" else (cfg.payload.mass, cfg.payload.inertia)
    mx = c.mass + m.rotor_inertia / c.pinion_radius**2 + m.shaft_inertia / m.shaft_radius**2 + rhoA * l + Mp
    dx = c.rack_damping + m.rotor_friction / c.pinion_radius**2 + m.shaft_friction / m.shaft_radius**2
    tip, tip_slope = md.phi(1.0), md.phi(1.0, 1) / l
    b = rhoA * l * md.integral() + Mp * tip
    Mq = rhoA * l * md.beam_mass_matrix() + Mp * np.outer(tip, tip) + Jp * np.outer(tip_slope, tip_slope)
    Kq = EI / l**3 * md.stiffness_matrix()
    n = N + 1
    M = np.zeros((n, n))
    M[0, 0], M[0, 1:], M[1:, 0], M[1:, 1:] = mx, b, b, Mq
    K = np.zeros((n, n))
    K[1:, 1:] = Kq
    D = np.zeros((n, n))
    D[0, 0], D[1:, 1:] = dx, cfg.beam.kelvin_voigt * Kq
    G = np.zeros((n, 1))
    G[0, 0] = 1.0
    Gw = np.zeros((n, 2))
    Gw[0, 0], Gw[1:, 0], Gw[1:, 1] = 1.0, tip, tip_slope
    cy = np.r_[1.0, md.phi(lam)]
    strain = np.r_[0.0, cfg.beam.thickness / 2 * md.phi(0.0, 2) / l**2]
    back_emf = m.torque_constant * m.back_emf_constant / (m.resistance * c.pinion_radius**2)
    return ModalRackArm(
        M, D, K, G, Gw, cy, strain, back_emf, m.torque_constant / (m.resistance * c.pinion_radius), lam, md, l
    )


# ---------------------------------------------------------------------------------------------
# Zero dynamics and lambda0.


def zero_dynamics_matrices(arm, lam):
    """(M_q - b phi(lam)^T, D_q, K_q): with y = 0, x_b'' = -phi^T q'' in the modal rows gives
    (M_q - b phi^T) q'' + D_q q' + K_q q = 0."""
    phi = arm.point(lam)[1:]
    b = arm.M[1:, 0]
    return arm.M[1:, 1:] - np.outer(b, phi), arm.D[1:, 1:], arm.K[1:, 1:]


def zero_dynamics_stiffness_ratios(arm, lam):
    """Eigenvalues nu of (M_q - b phi^T)^-1 K_q (s^2 = -nu undamped), via the finite ones of
    K_q^-1 (M_q - b phi^T) so that a singular M_q - b phi^T is no trouble: returns 1/nu."""
    Mz, _, Kz = zero_dynamics_matrices(arm, lam)
    return np.linalg.eigvals(np.linalg.solve(Kz, Mz))


def zero_dynamics_eigenvalues(arm, lam):
    """Eigenvalues s of (M_q - b phi^T) s^2 + D_q s + K_q = 0 (2N values, damping included)."""
    Mz, Dz, Kz = zero_dynamics_matrices(arm, lam)
    N = Kz.shape[0]
    a = np.block([[np.zeros((N, N)), np.eye(N)], [-Kz, -Dz]])
    bm = np.block([[np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), Mz]])
    s = sla.eigvals(a, bm)
    return s[np.isfinite(s)]


def zero_dynamics_stable(arm, lam):
    """True if every 1/nu is real and positive (all zeros on the imaginary axis, moved into the
    left half plane by any damping)."""
    r = zero_dynamics_stiffness_ratios(arm, lam)
    return bool(np.all(np.abs(r.imag) <= 1e-9 * np.abs(r)) and np.all(r.real > 0))


def lambda0(arm, lo=0.0, hi=1.0, grid=200, tol=1e-10):
    """Largest lambda in [0, hi] below which the zero dynamics stays stable; hi (the tip) when it
    never fails on the beam (then the tip itself may be assigned: use zero_dynamics_stable)."""
    lams = np.linspace(lo, hi, grid + 1)
    for a, b in itertools.pairwise(lams):
        if not zero_dynamics_stable(arm, b):
            while b - a > tol:
                mid = 0.5 * (a + b)
                a, b = (mid, b) if zero_dynamics_stable(arm, mid) else (a, mid)
            return 0.5 * (a + b)
    return hi


def transmission_zeros(arm, lam):
    """Zeros of y_lam(s)/f(s) of the full state-space model (Rosenbrock pencil), an independent
    route to the zero dynamics eigenvalues."""
    A, B, _ = arm.state_space()
    C = np.r_[arm.point(lam), np.zeros(arm.n)][None, :]
    nx = A.shape[0]
    P = np.block([[A, B], [C, np.zeros((1, 1))]])
    Q = np.zeros_like(P)
    Q[:nx, :nx] = np.eye(nx)
    z = sla.eigvals(P, Q)
    return z[np.isfinite(z)]
