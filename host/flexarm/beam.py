"""Exact Laplace-domain model of a flexible beam on a DC-motor-driven rack (Sasaki & Inooka),
re-derived, with its inverse dynamics in the time domain.

Derivation (seed eq. 1-19, redone; the seed's typos are noted)
------------------------------------------------------------------
Let W_s(r, t) be the absolute displacement of the beam, W_b(t) = W_s(0, t) the carriage, and
EI(1 + c d/dt) the Kelvin-Voigt bending stiffness. Hamilton's principle gives

    EI(1 + c d/dt) W_s'''' + rho A W_s.. = 0                                   (1)
    W_s(0) = W_b,  W_s'(0) = 0                                                  (2, 3)
    J_p W_s'..(l) = -EI(1 + c d/dt) W_s''(l) + M                                (4)
    M_p W_s..(l)  =  EI(1 + c d/dt) W_s'''(l) + F                               (5)
    M_e W_b.. + c_e W_b. = -EI(1 + c d/dt) W_s'''(0) + (K_tau / r_1) i          (6)
    (R + L d/dt) i = u - (K_b / r_1) W_b.

with M_e = M_0 + J_m1/r_1^2 + J_m2/r_2^2 (a mass: the seed's J-bar mixes M_0 l^2 with J/r^2) and
c_e = c_s + eps_1/r_1^2 + eps_2/r_2^2. The back-EMF is positive damping K_tau K_b/(R r_1^2)
(the seed prints it with the sign of negative damping); L = 0 gives the seed's model.

Nondimensional form: r = l x, W_s = l w, time scale T0 = sqrt(rho A l^4 / EI), alpha = s T0,
eta = c / T0, gamma = 1 + eta alpha (the seed's a13 lost the alpha). The Laplace transform of (1)
is w'''' = beta^4 w with beta^4 = -alpha^2 / gamma. Conditions, all divided by EI/l^2 (forces) or
EI/l (moments):

    w'(0) = 0                                                    (slope at the clamp)
    Jp alpha^2 w'(1) + gamma w''(1) = Mbar,     Mbar = M l / EI,  Jp = J_p / (rho A l^3)   (12)
    Mp alpha^2 w(1)  - gamma w'''(1) = Fbar,    Fbar = F l^2 / EI, Mp = M_p / (rho A l)    (13)
    (Je alpha^2 + eps alpha) w(0) + gamma w'''(0) = K1 (u - kb alpha w(0)) / (1 + tau_e alpha)  (14)

with Je = M_e/(rho A l), eps = c_e l^3/(EI T0), K1 = K_tau l^2/(EI R r_1) (per volt),
kb = K_b l/(r_1 T0), tau_e = L/(R T0). With base-motion input, (14) is replaced by w(0) = w_b
(the seed's a31 = a32 = 0, a33 = 1).

Inverse problem: the desired tip w(1) together with the slope, (12) and (13) are four linear
equations in the four coefficients of w; W_b = l w(0) follows, and (14) gives u in one line.
Forward problem: slope, (12), (13), (14) (or w(0) = w_b) give w for a given input.

Basis. The seed's cos/sin/cosh/sinh basis overflows and, long before that, makes the matrix
singular in double precision. The default "bounded" basis is w = sum_i c_i exp(lam_i (x - rho_i))
with lam_i = beta {1, -1, i, -i} and rho_i = 1 where Re lam_i > 0, else 0: every entry is O(1).
For |beta| < 1, where the exponentials become nearly dependent, the Krylov (Duncan) functions
f_j(x) = sum_m beta^(4m) x^(4m+j) / (4m+j)!, j = 0..3, are used instead (entire in beta^4, exact
at s = 0). All bases give the same physical answer; tests compare them.

Poles. The inverse transfer functions (u and W_b per desired tip metre, per tip newton, per tip
newton-metre) all share one denominator: the characteristic function D(s) = det of the inverse
problem in the Krylov basis (entire in the right half plane). Its right-half-plane zeros are the
non-minimum-phase zeros of the tip: a bounded inverse must be two-sided there. `rhp_poles`
counts them with the argument principle on a box and refines them with Newton's method.

Band limit and contour. With Kelvin-Voigt damping |u(i w)| per tip metre grows like
exp(0.92 (w T0/eta)^(1/4)), faster than any power, so the exact inverse of a move with jumps in
acceleration does not exist; `inverse_dynamics` multiplies the task transforms by the entire
function exp((s/w_c)^2) (a Gaussian smoothing of the task, `cfg.inverse.bandwidth`). The time
signals then come either from Hosono's series on Re s = a/t (when no RHP pole crossing matters,
see `choose_contour`) or from the fixed line Re s = sigma between 0 and the first RHP pole
(two-sided, `flexarm.laplace.invert_line`); both give the same function where both apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .section import beam_section
from .timegrid import inverse_grid

# Fourth roots of unity: the four exponents lam_i = beta * _ROOTS.
_ROOTS = np.array([1.0, -1.0, 1.0j, -1.0j])
_KRYLOV_BELOW = 1.0       # |beta| below which the Krylov series basis is used
_KRYLOV_TERMS = 14        # series terms; |beta| < 1 gives a truncation error < 1e-60


# ---------------------------------------------------------------------------------------------
# Parameters


@dataclass(frozen=True)
class RackArm:
    """The beam on the rack with its drive, in SI units; nondimensional groups as properties.

    Build it from a validated `rack_arm` config with `RackArm.from_config(cfg)`.
    """

    length: float            # l, m
    EI: float                # bending stiffness, N m^2
    rhoA: float              # mass per length, kg/m
    kelvin_voigt: float      # c, s
    thickness: float         # m (root strain = (h/2) W''(0))
    payload_mass: float      # M_p, kg
    payload_inertia: float   # J_p, kg m^2
    carriage_mass: float     # M_0, kg
    rack_damping: float      # c_s, N s/m
    pinion_radius: float     # r_1, m
    resistance: float        # R, ohm
    inductance: float        # L, H
    torque_constant: float   # K_tau, N m/A
    back_emf_constant: float  # K_b, V s/rad
    rotor_inertia: float     # J_m1, kg m^2
    shaft_inertia: float     # J_m2, kg m^2
    shaft_radius: float      # r_2, m
    rotor_friction: float    # eps_1, N m s
    shaft_friction: float    # eps_2, N m s
    input: str = "voltage"   # "voltage" or "base_motion"

    @classmethod
    def from_config(cls, cfg, input: str | None = None) -> "RackArm":
        """From a `rack_arm` config (SI); `input` overrides `cfg.inverse.input`."""
        b, p, c, m = cfg.beam, cfg.payload, cfg.carriage, cfg.motor
        sec = beam_section(b)
        return cls(
            length=sec.length, EI=sec.EI, rhoA=sec.rhoA, kelvin_voigt=b.kelvin_voigt,
            thickness=b.thickness, payload_mass=p.mass, payload_inertia=p.inertia,
            carriage_mass=c.mass, rack_damping=c.rack_damping, pinion_radius=c.pinion_radius,
            resistance=m.resistance, inductance=m.inductance, torque_constant=m.torque_constant,
            back_emf_constant=m.back_emf_constant, rotor_inertia=m.rotor_inertia,
            shaft_inertia=m.shaft_inertia, shaft_radius=m.shaft_radius,
            rotor_friction=m.rotor_friction, shaft_friction=m.shaft_friction,
            input=input or cfg.inverse.input)

    # --- SI lumped quantities -----------------------------------------------------------------
    @property
    def effective_mass(self) -> float:
        """M_e = M_0 + J_m1/r_1^2 + J_m2/r_2^2: carriage plus reflected rotor and shaft, kg."""
        return (self.carriage_mass + self.rotor_inertia / self.pinion_radius**2
                + self.shaft_inertia / self.shaft_radius**2)

    @property
    def mechanical_damping(self) -> float:
        """c_e = c_s + eps_1/r_1^2 + eps_2/r_2^2, N s/m (back-EMF not included)."""
        return (self.rack_damping + self.rotor_friction / self.pinion_radius**2
                + self.shaft_friction / self.shaft_radius**2)

    @property
    def emf_damping(self) -> float:
        """Back-EMF damping K_tau K_b / (R r_1^2), N s/m (positive: it brakes the carriage)."""
        return self.torque_constant * self.back_emf_constant / (self.resistance * self.pinion_radius**2)

    @property
    def total_mass(self) -> float:
        """Everything the drive accelerates when the beam is rigid, kg."""
        return self.effective_mass + self.rhoA * self.length + self.payload_mass

    # --- nondimensional groups (eq. 15, re-derived) ------------------------------------------
    @property
    def T0(self) -> float:
        """Time scale sqrt(rho A l^4 / EI), s."""
        return math.sqrt(self.rhoA * self.length**4 / self.EI)

    @property
    def eta(self) -> float:
        return self.kelvin_voigt / self.T0

    @property
    def Mp(self) -> float:
        return self.payload_mass / (self.rhoA * self.length)

    @property
    def Jp(self) -> float:
        return self.payload_inertia / (self.rhoA * self.length**3)

    @property
    def Je(self) -> float:
        return self.effective_mass / (self.rhoA * self.length)

    @property
    def eps(self) -> float:
        return self.mechanical_damping * self.length**3 / (self.EI * self.T0)

    @property
    def K1(self) -> float:
        return self.torque_constant * self.length**2 / (self.EI * self.resistance * self.pinion_radius)

    @property
    def kb(self) -> float:
        return self.back_emf_constant * self.length / (self.pinion_radius * self.T0)

    @property
    def tau_e(self) -> float:
        return self.inductance / (self.resistance * self.T0)

    @property
    def force_scale(self) -> float:
        """EI / l^2, N: Fbar = F / force_scale."""
        return self.EI / self.length**2

    @property
    def moment_scale(self) -> float:
        """EI / l, N m: Mbar = M / moment_scale."""
        return self.EI / self.length

    # --- dispersion -----------------------------------------------------------------------------
    def beta4(self, s):
        """beta^4 = -alpha^2 / (1 + eta alpha), alpha = s T0 (eq. 15 with the alpha in place)."""
        alpha = np.asarray(s, dtype=complex) * self.T0
        return -alpha**2 / (1.0 + self.eta * alpha)

    # --- transfer functions -------------------------------------------------------------------
    def inverse_tf(self, s, fractions: Sequence[float] = (), basis: str = "auto") -> "InverseTF":
        """Inverse transfer functions at complex `s` (any shape), SI.

        Columns (last axis, length 3): per metre of desired tip position, per newton of tip
        force, per newton-metre of tip moment. Returns u (V), w_b (m) and w_at (m) at each of
        `fractions` of the length (absolute displacement), each of shape s.shape + (3,) and
        s.shape + (len(fractions), 3).
        """
        s = np.asarray(s, dtype=complex)
        x = np.asarray(fractions, dtype=float).reshape(-1)
        alpha = s * self.T0
        gamma = 1.0 + self.eta * alpha
        a2 = alpha**2
        d0, d1, dx = _basis_derivs(self.beta4(s), x, basis)      # (..., 4 orders, 4 funcs)
        A = np.empty(s.shape + (4, 4), dtype=complex)
        A[..., 0, :] = d0[..., 1, :]                                       # w'(0) = 0
        A[..., 1, :] = d1[..., 0, :]                                       # w(1) = tip
        A[..., 2, :] = (self.Jp * a2)[..., None] * d1[..., 1, :] + gamma[..., None] * d1[..., 2, :]   # (12)
        A[..., 3, :] = (self.Mp * a2)[..., None] * d1[..., 0, :] - gamma[..., None] * d1[..., 3, :]   # (13)
        rhs = np.zeros(s.shape + (4, 3), dtype=complex)
        rhs[..., 1, 0] = 1.0 / self.length           # per metre of tip position
        rhs[..., 3, 1] = 1.0 / self.force_scale      # per newton of tip force
        rhs[..., 2, 2] = 1.0 / self.moment_scale     # per newton-metre of tip moment
        coef = _solve(A, rhs)                                              # (..., 4, 3)
        wb = np.einsum("...i,...ic->...c", d0[..., 0, :], coef)
        shear0 = np.einsum("...i,...ic->...c", d0[..., 3, :], coef)
        u = self.voltage_eq14(alpha, gamma, wb, shear0)
        w_at = np.einsum("...xi,...ic->...xc", dx[..., 0, :, :], coef)
        return InverseTF(u=u, w_b=wb * self.length, w_at=w_at * self.length, fractions=x)

    def voltage_eq14(self, alpha, gamma, wb, shear0):
        """Armature voltage from the base equation (14) given w(0) and w'''(0) (nondimensional)."""
        alpha = alpha[..., None]
        gamma = gamma[..., None]
        carriage = (self.Je * alpha**2 + self.eps * alpha) * wb + gamma * shear0
        return (1.0 + self.tau_e * alpha) * carriage / self.K1 + self.kb * alpha * wb

    def forward_tf(self, s, fractions: Sequence[float] = (), input: str | None = None,
                   basis: str = "auto") -> "ForwardTF":
        """Forward transfer functions at complex `s`, SI.

        Columns (last axis, length 3): per unit of the input (volt for `input="voltage"`, metre
        of base displacement for `"base_motion"`), per newton of tip force, per newton-metre of
        tip moment. Returns tip and base displacement (m), displacement at `fractions` (m,
        absolute) and root strain (h/2) W''(0) (-, the surface on the side opposite to +W).
        """
        input = input or self.input
        s = np.asarray(s, dtype=complex)
        x = np.asarray(fractions, dtype=float).reshape(-1)
        alpha = s * self.T0
        gamma = 1.0 + self.eta * alpha
        a2 = alpha**2
        d0, d1, dx = _basis_derivs(self.beta4(s), x, basis)
        A = np.empty(s.shape + (4, 4), dtype=complex)
        A[..., 0, :] = d0[..., 1, :]
        A[..., 2, :] = (self.Jp * a2)[..., None] * d1[..., 1, :] + gamma[..., None] * d1[..., 2, :]
        A[..., 3, :] = (self.Mp * a2)[..., None] * d1[..., 0, :] - gamma[..., None] * d1[..., 3, :]
        rhs = np.zeros(s.shape + (4, 3), dtype=complex)
        if input == "voltage":
            drive = 1.0 + self.tau_e * alpha
            base = self.Je * a2 + self.eps * alpha + self.K1 * self.kb * alpha / drive
            A[..., 1, :] = base[..., None] * d0[..., 0, :] + gamma[..., None] * d0[..., 3, :]
            rhs[..., 1, 0] = self.K1 / drive
        elif input == "base_motion":
            A[..., 1, :] = d0[..., 0, :]
            rhs[..., 1, 0] = 1.0 / self.length
        else:
            raise ValueError(f"input must be 'voltage' or 'base_motion', not {input!r}")
        rhs[..., 3, 1] = 1.0 / self.force_scale
        rhs[..., 2, 2] = 1.0 / self.moment_scale
        coef = _solve(A, rhs)
        tip = np.einsum("...i,...ic->...c", d1[..., 0, :], coef) * self.length
        wb = np.einsum("...i,...ic->...c", d0[..., 0, :], coef) * self.length
        strain = np.einsum("...i,...ic->...c", d0[..., 2, :], coef) * (self.thickness / (2 * self.length))
        w_at = np.einsum("...xi,...ic->...xc", dx[..., 0, :, :], coef) * self.length
        return ForwardTF(tip=tip, w_b=wb, w_at=w_at, root_strain=strain, fractions=x, input=input)

    # --- inverse problem with given load transforms --------------------------------------------
    def inverse(self, s, tip=None, force=None, moment=None, fractions: Sequence[float] = (),
                basis: str = "auto") -> "InverseSolution":
        """u(s) (V s), W_b(s) (m s) and W_s(lambda l, s) for desired tip transform `tip` (m s),
        tip force `force` (N s) and moment `moment` (N m s), each an array like s or None."""
        tf = self.inverse_tf(s, fractions, basis)
        s = np.asarray(s, dtype=complex)
        loads = np.stack([np.zeros(s.shape, complex) if v is None else np.broadcast_to(v, s.shape)
                          for v in (tip, force, moment)], axis=-1)
        return InverseSolution(u=np.sum(tf.u * loads, -1), w_b=np.sum(tf.w_b * loads, -1),
                               w_at=np.sum(tf.w_at * loads[..., None, :], -1), fractions=tf.fractions)

    def displacement_at(self, fraction, s, tip=None, force=None, moment=None, basis: str = "auto"):
        """Absolute displacement W_s(fraction * l, s) (m s) of the inverse solution: the
        lambda-output reference for a desired tip transform and tip load transforms."""
        return self.inverse(s, tip, force, moment, (fraction,), basis).w_at[..., 0]

    # --- characteristic function and right-half-plane poles ------------------------------------
    def log_characteristic(self, s):
        """log D(s): D is the determinant of the inverse problem in the Krylov basis (analytic in
        the right half plane; its zeros are the poles of every inverse transfer function).
        Computed from the bounded basis without overflow: D = det_B exp(sum lam rho) / V(lam)."""
        s = np.asarray(s, dtype=complex)
        alpha = s * self.T0
        gamma = 1.0 + self.eta * alpha
        a2 = alpha**2
        b4 = self.beta4(s)
        beta = _fourth_root(b4)
        lam = beta[..., None] * _ROOTS
        rho = (lam.real > 0).astype(float)
        d0 = _exp_derivs(lam, rho, 0.0)
        d1 = _exp_derivs(lam, rho, 1.0)
        A = np.empty(s.shape + (4, 4), dtype=complex)
        A[..., 0, :] = d0[..., 1, :]
        A[..., 1, :] = d1[..., 0, :]
        A[..., 2, :] = (self.Jp * a2)[..., None] * d1[..., 1, :] + gamma[..., None] * d1[..., 2, :]
        A[..., 3, :] = (self.Mp * a2)[..., None] * d1[..., 0, :] - gamma[..., None] * d1[..., 3, :]
        sign, logdet = np.linalg.slogdet(A)
        vander = np.ones(s.shape, dtype=complex)
        for i in range(4):
            for j in range(i + 1, 4):
                vander = vander * (lam[..., j] - lam[..., i])
        return np.log(sign) + logdet + np.sum(lam * rho, -1) - np.log(vander)

    def rhp_poles(self, sigma_max: float, omega_max: float, sigma_min: float | None = None,
                  tol: float = 1e-10) -> "PoleReport":
        """Poles of u(s) and W_b(s) in the box sigma_min <= Re s <= sigma_max, |Im s| <= omega_max
        (1/s): counted with the argument principle, located by bisecting the box, refined with
        Newton's method on log D. Returns them sorted by real part, with the count."""
        sigma_min = 1e-6 / self.T0 if sigma_min is None else sigma_min
        count = _winding(self.log_characteristic, sigma_min, sigma_max, -omega_max, omega_max)
        poles = []
        _locate(self.log_characteristic, (sigma_min, sigma_max, -omega_max, omega_max), count,
                poles, tol * max(sigma_max, omega_max), depth=0)
        poles = np.array(sorted(poles, key=lambda z: (z.real, z.imag)), dtype=complex)
        return PoleReport(poles=poles, count=count, box=(sigma_min, sigma_max, omega_max))


@dataclass
class InverseTF:
    u: np.ndarray          # (..., 3) V per [m, N, N m]
    w_b: np.ndarray        # (..., 3) m per [m, N, N m]
    w_at: np.ndarray       # (..., n, 3) m per [m, N, N m]
    fractions: np.ndarray


@dataclass
class InverseSolution:
    u: np.ndarray
    w_b: np.ndarray
    w_at: np.ndarray       # (..., n)
    fractions: np.ndarray


@dataclass
class ForwardTF:
    tip: np.ndarray        # (..., 3) m per [input, N, N m]
    w_b: np.ndarray
    w_at: np.ndarray       # (..., n, 3)
    root_strain: np.ndarray
    fractions: np.ndarray
    input: str


@dataclass
class PoleReport:
    poles: np.ndarray      # complex, 1/s
    count: int             # zeros of D counted by the argument principle in the box
    box: tuple             # (sigma_min, sigma_max, omega_max), 1/s


# ---------------------------------------------------------------------------------------------
# Bases: derivative tables d[..., k, i] = k-th derivative of basis function i at a point.


def _fourth_root(b4):
    """A fourth root of beta^4 (which one does not matter: the exponent set is the same)."""
    return np.sqrt(np.sqrt(b4))


def _exp_derivs(lam, rho, x):
    """Bounded exponential basis exp(lam (x - rho)) and its first three derivatives."""
    out = np.empty(lam.shape[:-1] + (4, 4), dtype=complex)
    out[..., 0, :] = np.exp(lam * (x - rho))
    for k in range(1, 4):
        out[..., k, :] = out[..., k - 1, :] * lam
    return out


def _krylov_derivs(b4, x: float):
    """Krylov functions f_j(x) = sum_m b^m x^(4m+j)/(4m+j)! and derivatives (f_j' = f_(j-1),
    f_0' = b f_3): exact and well conditioned for small |beta|, including s = 0."""
    b4 = np.asarray(b4, dtype=complex)
    f = []
    for j in range(4):
        term = np.full(b4.shape, x**j / math.factorial(j), dtype=complex)
        total = np.zeros(b4.shape, dtype=complex)
        for m in range(_KRYLOV_TERMS):
            total = total + term
            n = 4 * m + j
            term = term * b4 * x**4 / ((n + 1) * (n + 2) * (n + 3) * (n + 4))
        f.append(total)
    rows = [[f[j - k] if j >= k else b4 * f[j - k + 4] for j in range(4)] for k in range(4)]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _trig_derivs(beta, x):
    """The seed's basis cos, sin, cosh, sinh of beta x (eq. 16) and derivatives; overflows and
    loses conditioning for large |beta| (kept to cross-check the bounded basis)."""
    bx = beta * x
    c, s_, ch, sh = np.cos(bx), np.sin(bx), np.cosh(bx), np.sinh(bx)
    b = beta
    rows = [
        [c, s_, ch, sh],
        [-b * s_, b * c, b * sh, b * ch],
        [-b**2 * c, -b**2 * s_, b**2 * ch, b**2 * sh],
        [b**3 * s_, -b**3 * c, b**3 * sh, b**3 * ch],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _basis_derivs(b4, x, basis: str):
    """Derivative tables at x = 0, x = 1 and at each of the points `x` (shape (..., 4, n, 4))."""
    b4 = np.asarray(b4, dtype=complex)
    beta = _fourth_root(b4)
    shape = b4.shape
    d0 = np.empty(shape + (4, 4), dtype=complex)
    d1 = np.empty(shape + (4, 4), dtype=complex)
    dx = np.empty(shape + (4, x.size, 4), dtype=complex)
    if basis == "auto":
        small = np.abs(beta) < _KRYLOV_BELOW
        groups = [("krylov", small), ("bounded", ~small)]
    elif basis in ("krylov", "bounded", "trig"):
        groups = [(basis, np.ones(shape, dtype=bool))]
    else:
        raise ValueError(f"unknown basis {basis!r}")
    for kind, mask in groups:
        if not mask.any():
            continue
        if mask.all():          # one basis for every node: no masked copies
            return _one_basis(kind, b4, beta, x)
        bm, qm = b4[mask], beta[mask]
        if kind == "krylov":
            d0[mask] = _krylov_derivs(bm, 0.0)
            d1[mask] = _krylov_derivs(bm, 1.0)
            if x.size:
                dx[mask] = np.stack([_krylov_derivs(bm, xi) for xi in x], axis=-2)
        elif kind == "bounded":
            lam = qm[..., None] * _ROOTS
            rho = (lam.real > 0).astype(float)
            d0[mask] = _exp_derivs(lam, rho, 0.0)
            d1[mask] = _exp_derivs(lam, rho, 1.0)
            if x.size:
                dx[mask] = np.stack([_exp_derivs(lam, rho, xi) for xi in x], axis=-2)
        else:
            d0[mask] = _trig_derivs(qm, 0.0)
            d1[mask] = _trig_derivs(qm, 1.0)
            if x.size:
                dx[mask] = np.stack([_trig_derivs(qm, xi) for xi in x], axis=-2)
    return d0, d1, dx


def _one_basis(kind, b4, beta, x):
    if kind == "krylov":
        tables = [_krylov_derivs(b4, xi) for xi in (0.0, 1.0, *x)]
    elif kind == "bounded":
        lam = beta[..., None] * _ROOTS
        rho = (lam.real > 0).astype(float)
        tables = [_exp_derivs(lam, rho, xi) for xi in (0.0, 1.0, *x)]
    else:
        tables = [_trig_derivs(beta, xi) for xi in (0.0, 1.0, *x)]
    dx = np.stack(tables[2:], axis=-2) if x.size else np.empty(b4.shape + (4, 0, 4), dtype=complex)
    return tables[0], tables[1], dx


def _solve(A, rhs):
    """Batched solve with row equilibration (rows mix alpha^2 and beta^3 scales)."""
    scale = np.max(np.abs(A), axis=-1, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.solve(A / scale, rhs / scale)


# ---------------------------------------------------------------------------------------------
# Argument principle and Newton refinement


def _winding(logf: Callable, x0, x1, y0, y1, n0: int = 64) -> int:
    """Number of zeros of exp(logf) inside the rectangle, by summing phase increments along its
    boundary; segments whose phase step exceeds 0.4 rad are subdivided."""
    corners = [complex(x0, y0), complex(x1, y0), complex(x1, y1), complex(x0, y1), complex(x0, y0)]
    total = 0.0
    for a, b in zip(corners[:-1], corners[1:]):
        u = np.linspace(0.0, 1.0, n0 + 1)
        for _ in range(40):
            z = a + (b - a) * u
            lf = logf(z)
            step = np.angle(np.exp(1j * (lf[1:] - lf[:-1]).imag))
            bad = np.abs(step) > 0.4
            if not bad.any() or u.size > 200000:
                break
            mids = 0.5 * (u[:-1] + u[1:])[bad]
            u = np.sort(np.concatenate([u, mids]))
        total += step.sum()
    return int(round(total / (2 * math.pi)))


def _newton(logf: Callable, z: complex, tol: float, iters: int = 60) -> complex | None:
    """Newton's method on log D (step D/D'), with a central-difference derivative whose step
    shrinks with the Newton step so that it never straddles the zero."""
    h = 1e-6 * max(abs(z), 1.0)
    for _ in range(iters):
        lp, lm = logf(np.array([z + h, z - h]))
        d = lp - lm                            # log(D(z+h)/D(z-h)), principal branch
        dlog = (d.real + 1j * np.angle(np.exp(1j * d.imag))) / (2 * h)     # D'/D
        if not np.isfinite(dlog) or dlog == 0:
            return None
        step = 1.0 / dlog
        z = z - step
        if abs(step) < tol:
            return z
        h = max(min(h, 1e-2 * abs(step)), 1e-12 * max(abs(z), 1.0))
    return None


def _locate(logf, box, count, out, tol, depth):
    """Bisect the box until each part holds one zero, then refine it with Newton's method."""
    x0, x1, y0, y1 = box
    if count <= 0:
        return
    if count == 1 and depth > 0 or depth > 40:
        z = _newton(logf, complex(0.5 * (x0 + x1), 0.5 * (y0 + y1)), tol)
        if z is not None and x0 - tol <= z.real <= x1 + tol and y0 - tol <= z.imag <= y1 + tol:
            out.append(z)
            return
        if depth > 40:
            return
    # split the longer side slightly off-centre so that real zeros never lie on a cut
    if (x1 - x0) >= (y1 - y0):
        xm = x0 + 0.4871 * (x1 - x0)
        parts = [(x0, xm, y0, y1), (xm, x1, y0, y1)]
    else:
        ym = y0 + 0.5129 * (y1 - y0)
        parts = [(x0, x1, y0, ym), (x0, x1, ym, y1)]
    first = _winding(logf, *parts[0])
    _locate(logf, parts[0], first, out, tol, depth + 1)
    _locate(logf, parts[1], count - first, out, tol, depth + 1)


# ---------------------------------------------------------------------------------------------
# The task: desired tip move and tip loads (seed Fig. 2, 3), as transforms and in time


@dataclass(frozen=True)
class Piece:
    """One delay-split term coef * exp(-delay s) / s**power of a task transform (SI)."""

    delay: float
    coef: float
    power: int

    def __call__(self, s):
        """The term without its delay factor: coef / s**power."""
        return self.coef / np.asarray(s, dtype=complex) ** self.power


def tip_move_pieces(task) -> list[Piece]:
    """Bang-bang tip move stroke e^{-t0 s}(1 - e^{-T s})^2 / (T^2 s^3), T = duration/2, split
    into its three delayed 1/s^3 terms."""
    T = task.move_duration / 2.0
    k = task.stroke / T**2
    t0 = task.move_start
    return [Piece(t0, k, 3), Piece(t0 + T, -2.0 * k, 3), Piece(t0 + 2 * T, k, 3)]


def ramp_pieces(amplitude: float, onset: float, rise: float) -> list[Piece]:
    """Load ramp amplitude e^{-onset s}(1 - e^{-rise s}) / (rise s^2), split into two terms."""
    k = amplitude / rise
    return [Piece(onset, k, 2), Piece(onset + rise, -k, 2)]


def _delay_factor(delay: float, s, omega_c: float | None):
    """exp(-delay s), times the band limit exp((s/omega_c)^2) when omega_c is given, combined in
    one exponent so that neither factor overflows alone on Hosono's nodes (Re s up to a/dt)."""
    expo = -delay * s
    if omega_c is not None:
        expo = expo + (s / omega_c) ** 2
    return np.exp(expo)


def tip_move_transform(task, s, omega_c: float | None = None):
    """Laplace transform of the desired tip position, m s (whole, delays kept); with `omega_c`
    (rad/s) times the band limit exp((s/omega_c)^2)."""
    s = np.asarray(s, dtype=complex)
    T = task.move_duration / 2.0
    return task.stroke * _delay_factor(task.move_start, s, omega_c) * np.expm1(-T * s) ** 2 / (T**2 * s**3)


def ramp_transform(amplitude: float, onset: float, rise: float, s, omega_c: float | None = None):
    """Laplace transform of a load ramped from 0 at `onset` to `amplitude` at onset + rise
    (with `omega_c`: times the band limit)."""
    s = np.asarray(s, dtype=complex)
    return -amplitude * _delay_factor(onset, s, omega_c) * np.expm1(-rise * s) / (rise * s**2)


def _smoothed_power(t, delay: float, k: int, omega_c: float | None):
    """(t - delay)_+^k / k!, or its convolution with the Gaussian of the band limit
    exp((s/omega_c)^2) (std sg = sqrt(2)/omega_c): closed forms in Phi(z), phi(z), z = (t-delay)/sg."""
    x = np.asarray(t, dtype=float) - delay
    if omega_c is None:
        xp = np.maximum(x, 0.0)
        return (x >= 0).astype(float) if k == 0 else xp**k / math.factorial(k)
    from scipy.special import ndtr
    sg = math.sqrt(2.0) / omega_c
    z = x / sg
    Phi, phi = ndtr(z), np.exp(-0.5 * z**2) / math.sqrt(2 * math.pi)
    if k == 0:
        return Phi
    if k == 1:
        return sg * (z * Phi + phi)
    if k == 2:
        return sg**2 * ((z**2 + 1) * Phi + z * phi) / 2
    raise ValueError("k must be 0, 1 or 2")


def tip_move(task, t, omega_c: float | None = None):
    """Desired tip position, velocity and acceleration at times t (m, m/s, m/s^2); with
    `omega_c` the band-limited path (Gaussian-smoothed) that the inverse tracks."""
    t = np.asarray(t, dtype=float)
    x = np.zeros_like(t)
    xd = np.zeros_like(t)
    xdd = np.zeros_like(t)
    for p in tip_move_pieces(task):
        x += p.coef * _smoothed_power(t, p.delay, 2, omega_c)
        xd += p.coef * _smoothed_power(t, p.delay, 1, omega_c)
        xdd += p.coef * _smoothed_power(t, p.delay, 0, omega_c)
    return x, xd, xdd


def ramp(amplitude: float, onset: float, rise: float, t, omega_c: float | None = None):
    """Load ramp at times t (its own unit); with `omega_c` the band-limited ramp."""
    return sum(p.coef * _smoothed_power(t, p.delay, 1, omega_c)
               for p in ramp_pieces(amplitude, onset, rise)) + np.zeros(np.shape(t))


def task_transforms(task, s, omega_c: float | None = None):
    """(tip position m s, tip force N s, tip moment N m s) transforms of `cfg.task` at s; with
    `omega_c` (rad/s) each is multiplied by the Gaussian band limit exp((s/omega_c)^2)."""
    return (tip_move_transform(task, s, omega_c),
            ramp_transform(task.force_amplitude, task.force_onset, task.force_rise, s, omega_c),
            ramp_transform(task.moment_amplitude, task.moment_onset, task.moment_rise, s, omega_c))


def band_limit(cfg) -> float:
    """omega_c = 2 pi cfg.inverse.bandwidth (rad/s) of the Gaussian band limit exp((s/omega_c)^2).

    Why: with Kelvin-Voigt damping |u(i omega)| per tip metre grows like
    exp(0.92 (omega T0/eta)^(1/4)) while a move with jumps in acceleration decays only like
    omega^-3, so the exact inverse does not exist (the Bromwich integral diverges; truncated
    series give answers that depend on the number of terms). The band limit makes it the exact
    inverse of the task convolved with a Gaussian of std sqrt(2)/omega_c in time; it is entire,
    so every contour gives the same function."""
    return 2.0 * math.pi * cfg.inverse.bandwidth


# ---------------------------------------------------------------------------------------------
# Time-domain inverse dynamics


@dataclass
class InverseDynamics:
    """Result of `inverse_dynamics` (SI). `lambdas[k]` -> (y, y', y'') at r = lambda l."""

    t: np.ndarray                      # s
    u: np.ndarray                      # V, armature voltage
    w_b: np.ndarray                    # m, base (carriage) displacement
    w_tip: np.ndarray                  # m, desired tip position, band-limited (what u tracks)
    outputs: dict                      # lambda -> (y m, y' m/s, y'' m/s^2), absolute
    contour: dict                      # how the Bromwich integral was evaluated
    poles: np.ndarray                  # RHP poles of u(s), W_b(s) (1/s), sorted by real part
    residues: np.ndarray               # residue of U(s) (V) at each pole
    peak_voltage_V: float
    preactuation_start_s: float | None  # first time |u| >= threshold before the task starts
    error_estimate: dict
    input: str = "voltage"

    def summary(self) -> dict:
        """JSON-ready summary (poles as [re, im] pairs)."""
        return {
            "input": self.input,
            "contour": self.contour,
            "poles_per_s": [[float(p.real), float(p.imag)] for p in self.poles],
            "pole_residues_V": [[float(r.real), float(r.imag)] for r in self.residues],
            "peak_voltage_V": self.peak_voltage_V,
            "peak_base_displacement_m": float(np.max(np.abs(self.w_b))),
            "preactuation_start_s": self.preactuation_start_s,
            "error_estimate": self.error_estimate,
            "samples": int(self.t.size),
            "sample_period_s": float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0,
        }


class _Memo:
    """Evaluate the inverse solution once per s array and serve each output from it: the
    inversion routine calls one transform at a time on the same nodes."""

    def __init__(self, arm: RackArm, task, fractions, omega_c: float | None, chunk: int = 40000):
        self.arm, self.task, self.fractions, self.chunk = arm, task, tuple(fractions), chunk
        self.omega_c = omega_c
        self.key = None
        self.value = None

    def _evaluate(self, s):
        flat = s.reshape(-1)
        n = len(self.fractions)
        out = np.empty((flat.size, 3 + n), dtype=complex)
        for i in range(0, flat.size, self.chunk):
            z = flat[i:i + self.chunk]
            tip, force, moment = task_transforms(self.task, z, self.omega_c)
            with np.errstate(over="ignore", invalid="ignore"):
                sol = self.arm.inverse(z, tip, force, moment, self.fractions)
            out[i:i + self.chunk, 0] = sol.u
            out[i:i + self.chunk, 1] = sol.w_b
            out[i:i + self.chunk, 2] = tip
            out[i:i + self.chunk, 3:] = sol.w_at
        return out.reshape(s.shape + (3 + n,))

    def get(self, s, column: int, power: int = 0):
        s = np.asarray(s, dtype=complex)
        if self.key is None or self.key.shape != s.shape or not np.array_equal(self.key, s):
            self.key = s.copy()
            self.value = self._evaluate(s)
        v = self.value[..., column]
        return v * s**power if power else v

    def function(self, column: int, power: int = 0) -> Callable:
        return lambda s: self.get(s, column, power)


def _residues(fun: Callable, poles, radius_rel: float = 1e-4, n: int = 32):
    """Residues of fun at simple poles, by the trapezoidal rule on a small circle."""
    poles = np.asarray(poles, dtype=complex)
    if poles.size == 0:
        return np.zeros(0, dtype=complex)
    theta = 2 * np.pi * (np.arange(n) + 0.5) / n
    r = radius_rel * np.abs(poles)[:, None] * np.exp(1j * theta)[None, :]
    return np.mean(fun(poles[:, None] + r) * r, axis=1)


def choose_contour(cfg, poles, residues, tol_V: float | None = None) -> dict:
    """Pick how to evaluate the Bromwich integral from the RHP poles (docs/design.md#the-tip-is-non-minimum-phase):

    Hosono's line sits at Re s = a/t. At times t < a / Re(s_k) it passes right of the pole s_k
    and adds a causal term of size up to |Res_k| e^a, absent from the bounded (two-sided)
    inverse. "hosono" is kept when that bound is below tol_V (default 1e-5 of the supply);
    otherwise the fixed line Re s = sigma in the strip 0 < Re s < Re s_1 is used ("line")."""
    a = cfg.inverse.hosono_a
    tol_V = 1e-5 * cfg.motor.supply_voltage if tol_V is None else tol_V
    bounds = np.abs(residues) * math.exp(a)
    bound = float(bounds.max()) if bounds.size else 0.0
    if not math.isfinite(bound):
        bound = math.inf
    s1 = float(np.min(poles.real)) if len(poles) else math.inf
    sigma = min(0.25 * s1, 2.0 / cfg.task.end_time)
    choice = cfg.inverse.contour
    if choice == "auto":
        choice = "hosono" if bound <= tol_V else "line"
    out = {"kind": choice, "requested": cfg.inverse.contour, "hosono_a": a,
           "terms": cfg.inverse.terms, "pole_crossing_bound_V": bound, "tolerance_V": tol_V,
           "first_rhp_pole_per_s": s1 if math.isfinite(s1) else None,
           "bandwidth_Hz": cfg.inverse.bandwidth,
           "smoothing_std_s": math.sqrt(2.0) / band_limit(cfg)}
    if choice == "line":
        out["sigma_per_s"] = sigma
    elif bound > tol_V:
        out["warning"] = (f"Hosono's line crosses RHP poles while they matter (bound {bound:.3g} V > "
                          f"{tol_V:.3g} V): the result holds an unbounded causal part; use contour = auto or line")
    return out


def hosono_terms_for(t, omega_c: float, minimum: int, cover: float = 4.5) -> np.ndarray:
    """Hosono series length per time: the nodes s_n = (a + i(n - 1/2) pi)/t must reach
    |Im s| = cover * omega_c, where the band limit is down to exp(-cover^2) (4.5: 2e-9); never
    fewer than `minimum` (cfg.inverse.terms). Rounded up to multiples of 100 (fewer calls)."""
    need = np.ceil(cover * omega_c * np.asarray(t, dtype=float) / math.pi / 100.0) * 100
    return np.maximum(need, minimum).astype(int)


def _task_delays(task) -> tuple:
    """All delays of the task's transforms (for the line method's asymptote fit)."""
    pieces = tip_move_pieces(task) + ramp_pieces(task.force_amplitude, task.force_onset, task.force_rise) \
        + ramp_pieces(task.moment_amplitude, task.moment_onset, task.moment_rise)
    return tuple(sorted({p.delay for p in pieces}))


def inverse_dynamics(cfg, lambdas: Sequence[float] = (), t=None, progress=None) -> InverseDynamics:
    """Inverse dynamics of the config's arm and task in the time domain (SI).

    On the grid 0, dt, ..., end_time (dt = cfg.inverse.sample_period) or on `t`: armature
    voltage u, base displacement w_b and the desired tip w_tip, and for each lambda in
    `lambdas` the absolute displacement y, y', y'' at r = lambda l (inverting Y, s Y, s^2 Y of
    the same solution). The task is band-limited by `cfg.inverse.bandwidth` (see `band_limit`).
    The contour follows `cfg.inverse.contour` ("auto" picks it from the RHP poles, see
    `choose_contour`); Hosono's series is lengthened with t so that it covers the band
    (`hosono_terms_for`). `progress(done, total)` is called as the pieces finish.
    Stable signature: used by the tables and inversion code.
    """
    from . import laplace

    arm = RackArm.from_config(cfg)
    task = cfg.task
    t = inverse_grid(cfg) if t is None else np.asarray(t, dtype=float)
    a = cfg.inverse.hosono_a
    wc = band_limit(cfg)
    lambdas = tuple(float(x) for x in lambdas)
    memo = _Memo(arm, task, lambdas, wc)

    tpos = t[t > 0]
    sig_max = a / (tpos.min() if tpos.size else cfg.inverse.sample_period)
    report = arm.rhp_poles(sig_max, sig_max)
    poles = report.poles

    def u_of_s(s):
        with np.errstate(over="ignore", invalid="ignore"):
            tip, force, moment = task_transforms(task, s, wc)
            return arm.inverse(s, tip, force, moment).u

    residues = _residues(u_of_s, poles)
    contour = choose_contour(cfg, poles, residues)
    contour["poles_counted"] = report.count
    contour["pole_box_per_s"] = [float(x) for x in report.box]

    jobs = [(0, 0), (1, 0), (2, 0)] + [(3 + k, p) for k in range(len(lambdas)) for p in (0, 1, 2)]
    results = np.zeros((len(jobs), t.size))
    done, total = 0, len(jobs)
    try:
        if contour["kind"] == "hosono":
            m = min(20, cfg.inverse.terms // 2)
            pos = np.nonzero(t > 0)[0]
            terms = hosono_terms_for(t[pos], wc, cfg.inverse.terms)
            groups = sorted(set(terms.tolist()))
            contour["euler_m"] = m
            contour["terms_range"] = [int(terms.min()), int(terms.max())] if terms.size else [0, 0]
            total = len(jobs) * len(groups)
            for n in groups:
                idx = pos[terms == n]
                for j, (col, power) in enumerate(jobs):
                    results[j, idx] = np.real(laplace.invert(memo.function(col, power), t[idx],
                                                             a=a, l=n - m, m=m,
                                                             times_per_call=idx.size))
                    done += 1
                    if progress is not None:
                        progress(done, total)
            if pos.size and pos.size < t.size:     # t = 0: nodes at infinity; hold the limit 0+
                results[:, t <= 0] = results[:, [pos[np.argmin(t[pos])]]]
        else:
            sigma = contour["sigma_per_s"]
            for j, (col, power) in enumerate(jobs):
                results[j] = np.real(laplace.invert_line(memo.function(col, power), t, sigma,
                                                         delays=_task_delays(task), tol=1e-8))
                done += 1
                if progress is not None:
                    progress(done, total)
    except ValueError as exc:          # flexarm.laplace: transform not finite on the nodes
        raise ValueError(f"inverse_dynamics ({contour['kind']} contour): {exc}") from exc

    u, w_b, tip_inv = results[:3]
    outputs = {lam: tuple(results[3 + 3 * k: 6 + 3 * k]) for k, lam in enumerate(lambdas)}
    w_tip = tip_move(task, t, wc)[0]

    peak = float(np.max(np.abs(u))) if u.size else 0.0
    start = min(task.move_start, task.force_onset if task.force_amplitude else math.inf,
                task.moment_onset if task.moment_amplitude else math.inf)
    threshold = 1e-3 * peak
    early = np.nonzero((np.abs(u) >= threshold) & (t < start))[0] if peak > 0 else []
    pre = float(t[early[0]]) if len(early) else None
    error = {
        "tip_inversion_max_m": float(np.max(np.abs(tip_inv - w_tip))) if t.size else 0.0,
        "band_limit_tip_max_m": float(np.max(np.abs(w_tip - tip_move(task, t)[0]))) if t.size else 0.0,
        "pole_crossing_bound_V": contour["pole_crossing_bound_V"],
        "hosono_alias_V": math.exp(-2 * a) * peak if contour["kind"] == "hosono" else None,
        "preactuation_threshold_V": threshold,
        "u_at_first_sample_V": float(u[0]) if u.size else 0.0,
    }
    return InverseDynamics(t=t, u=u, w_b=w_b, w_tip=w_tip, outputs=outputs, contour=contour,
                           poles=poles, residues=residues, peak_voltage_V=peak,
                           preactuation_start_s=pre, error_estimate=error, input=arm.input)
