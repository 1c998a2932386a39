"""Exact Laplace-domain model of a flexible beam on a DC-motor-driven rack (Sasaki & Inooka),
re-derived, with its inverse dynamics in the time domain.

Derivation (Sasaki & Inooka eq. 1-19, redone; the paper's typos are noted)
------------------------------------------------------------------
Let W_s(r, t) be the absolute displacement of the beam, W_b(t) = W_s(0, t) the carriage, and
EI(1 + c d/dt) the Kelvin-Voigt bending stiffness. Hamilton's principle gives

    EI(1 + c d/dt) W_s'''' + rho A W_s.. = 0                                   (1)
    W_s(0) = W_b,  W_s'(0) = 0                                                  (2, 3)
    J_p W_s'..(l) = -EI(1 + c d/dt) W_s''(l) + M                                (4)
    M_p W_s..(l)  =  EI(1 + c d/dt) W_s'''(l) + F                               (5)
    M_e W_b.. + c_e W_b. = -EI(1 + c d/dt) W_s'''(0) + (K_tau / r_1) i          (6)
    (R + L d/dt) i = u - (K_b / r_1) W_b.

with M_e = M_0 + J_m1/r_1^2 + J_m2/r_2^2 (a mass: the paper's J-bar mixes M_0 l^2 with J/r^2) and
c_e = c_s + eps_1/r_1^2 + eps_2/r_2^2. The back-EMF is positive damping K_tau K_b/(R r_1^2)
(the paper prints it with the sign of negative damping); L = 0 gives the paper's model.

Nondimensional form: r = l x, W_s = l w, time scale T0 = sqrt(rho A l^4 / EI), alpha = s T0,
eta = c / T0, gamma = 1 + eta alpha (the paper's a13 lost the alpha). The Laplace transform of (1)
is w'''' = beta^4 w with beta^4 = -alpha^2 / gamma. Conditions, all divided by EI/l^2 (forces) or
EI/l (moments):

    w'(0) = 0                                                    (slope at the clamp)
    Jp alpha^2 w'(1) + gamma w''(1) = Mbar,     Mbar = M l / EI,  Jp = J_p / (rho A l^3)   (12)
    Mp alpha^2 w(1)  - gamma w'''(1) = Fbar,    Fbar = F l^2 / EI, Mp = M_p / (rho A l)    (13)
    (Je alpha^2 + eps alpha) w(0) + gamma w'''(0) = K1 (u - kb alpha w(0)) / (1 + tau_e alpha)  (14)

with Je = M_e/(rho A l), eps = c_e l^3/(EI T0), K1 = K_tau l^2/(EI R r_1) (per volt),
kb = K_b l/(r_1 T0), tau_e = L/(R T0). With base-motion input, (14) is replaced by w(0) = w_b
(the paper's a31 = a32 = 0, a33 = 1).

Inverse problem: the desired tip w(1) together with the slope, (12) and (13) are four linear
equations in the four coefficients of w; W_b = l w(0) follows, and (14) gives u in one line.
Forward problem: slope, (12), (13), (14) (or w(0) = w_b) give w for a given input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..section import beam_section
from .bases import ROOTS, basis_derivs, exp_derivs, fourth_root, solve_rows
from .roots import PoleReport, locate_zeros, winding_number

__all__ = ["RackArm", "InverseTF", "InverseSolution", "ForwardTF"]


@dataclass(frozen=True)
class RackArm:
    """The beam on the rack with its drive, in SI units; nondimensional groups as properties.

    Build it from a validated `rack_arm` config with `RackArm.from_config(cfg)`.
    """

    length: float  # l, m
    EI: float  # bending stiffness, N m^2
    rhoA: float  # mass per length, kg/m
    kelvin_voigt: float  # c, s
    thickness: float  # m (root strain = (h/2) W''(0))
    payload_mass: float  # M_p, kg
    payload_inertia: float  # J_p, kg m^2
    carriage_mass: float  # M_0, kg
    rack_damping: float  # c_s, N s/m
    pinion_radius: float  # r_1, m
    resistance: float  # R, ohm
    inductance: float  # L, H
    torque_constant: float  # K_tau, N m/A
    back_emf_constant: float  # K_b, V s/rad
    rotor_inertia: float  # J_m1, kg m^2
    shaft_inertia: float  # J_m2, kg m^2
    shaft_radius: float  # r_2, m
    rotor_friction: float  # eps_1, N m s
    shaft_friction: float  # eps_2, N m s
    input: str = "voltage"  # "voltage" or "base_motion"

    @classmethod
    def from_config(cls, cfg, input: str | None = None) -> RackArm:
        """From a `rack_arm` config (SI); `input` overrides `cfg.inverse.input`."""
        b, p, c, m = cfg.beam, cfg.payload, cfg.carriage, cfg.motor
        sec = beam_section(b)
        return cls(
            length=sec.length,
            EI=sec.EI,
            rhoA=sec.rhoA,
            kelvin_voigt=b.kelvin_voigt,
            thickness=b.thickness,
            payload_mass=p.mass,
            payload_inertia=p.inertia,
            carriage_mass=c.mass,
            rack_damping=c.rack_damping,
            pinion_radius=c.pinion_radius,
            resistance=m.resistance,
            inductance=m.inductance,
            torque_constant=m.torque_constant,
            back_emf_constant=m.back_emf_constant,
            rotor_inertia=m.rotor_inertia,
            shaft_inertia=m.shaft_inertia,
            shaft_radius=m.shaft_radius,
            rotor_friction=m.rotor_friction,
            shaft_friction=m.shaft_friction,
            input=input or cfg.inverse.input,
        )

    # --- SI lumped quantities -----------------------------------------------------------------
    @property
    def effective_mass(self) -> float:
        """M_e = M_0 + J_m1/r_1^2 + J_m2/r_2^2: carriage plus reflected rotor and shaft, kg."""
        return (
            self.carriage_mass + self.rotor_inertia / self.pinion_radius**2 + self.shaft_inertia / self.shaft_radius**2
        )

    @property
    def mechanical_damping(self) -> float:
        """c_e = c_s + eps_1/r_1^2 + eps_2/r_2^2, N s/m (back-EMF not included)."""
        return (
            self.rack_damping + self.rotor_friction / self.pinion_radius**2 + self.shaft_friction / self.shaft_radius**2
        )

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
        return -(alpha**2) / (1.0 + self.eta * alpha)

    # --- transfer functions -------------------------------------------------------------------
    def inverse_tf(self, s, fractions: Sequence[float] = (), basis: str = "auto") -> InverseTF:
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
        d0, d1, dx = basis_derivs(self.beta4(s), x, basis)  # (..., 4 orders, 4 funcs)
        A = np.empty(s.shape + (4, 4), dtype=complex)
        A[..., 0, :] = d0[..., 1, :]  # w'(0) = 0
        A[..., 1, :] = d1[..., 0, :]  # w(1) = tip
        A[..., 2, :] = (self.Jp * a2)[..., None] * d1[..., 1, :] + gamma[..., None] * d1[..., 2, :]  # (12)
        A[..., 3, :] = (self.Mp * a2)[..., None] * d1[..., 0, :] - gamma[..., None] * d1[..., 3, :]  # (13)
        rhs = np.zeros(s.shape + (4, 3), dtype=complex)
        rhs[..., 1, 0] = 1.0 / self.length  # per metre of tip position
        rhs[..., 3, 1] = 1.0 / self.force_scale  # per newton of tip force
        rhs[..., 2, 2] = 1.0 / self.moment_scale  # per newton-metre of tip moment
        coef = solve_rows(A, rhs)  # (..., 4, 3)
        wb = np.einsum("...i,...ic->...c", d0[..., 0, :], coef)
        shear0 = np.einsum("...i,...ic->...c", d0[..., 3, :], coef)
        u = self.voltage_from_base(alpha, gamma, wb, shear0)
        w_at = np.einsum("...xi,...ic->...xc", dx[..., 0, :, :], coef)
        return InverseTF(u=u, w_b=wb * self.length, w_at=w_at * self.length, fractions=x)

    def voltage_from_base(self, alpha, gamma, wb, shear0):
        """Armature voltage from the base equation (14) given w(0) and w'''(0) (nondimensional)."""
        alpha = alpha[..., None]
        gamma = gamma[..., None]
        carriage = (self.Je * alpha**2 + self.eps * alpha) * wb + gamma * shear0
        return (1.0 + self.tau_e * alpha) * carriage / self.K1 + self.kb * alpha * wb

    def forward_tf(
        self, s, fractions: Sequence[float] = (), input: str | None = None, basis: str = "auto"
    ) -> ForwardTF:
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
        d0, d1, dx = basis_derivs(self.beta4(s), x, basis)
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
        coef = solve_rows(A, rhs)
        tip = np.einsum("...i,...ic->...c", d1[..., 0, :], coef) * self.length
        wb = np.einsum("...i,...ic->...c", d0[..., 0, :], coef) * self.length
        strain = np.einsum("...i,...ic->...c", d0[..., 2, :], coef) * (self.thickness / (2 * self.length))
        w_at = np.einsum("...xi,...ic->...xc", dx[..., 0, :, :], coef) * self.length
        return ForwardTF(tip=tip, w_b=wb, w_at=w_at, root_strain=strain, fractions=x, input=input)

    # --- inverse problem with given load transforms --------------------------------------------
    def inverse(
        self, s, tip=None, force=None, moment=None, fractions: Sequence[float] = (), basis: str = "auto"
    ) -> InverseSolution:
        """u(s) (V s), W_b(s) (m s) and W_s(lambda l, s) for desired tip transform `tip` (m s),
        tip force `force` (N s) and moment `moment` (N m s), each an array like s or None."""
        tf = self.inverse_tf(s, fractions, basis)
        s = np.asarray(s, dtype=complex)
        loads = np.stack(
            [np.zeros(s.shape, complex) if v is None else np.broadcast_to(v, s.shape) for v in (tip, force, moment)],
            axis=-1,
        )
        return InverseSolution(
            u=np.sum(tf.u * loads, -1),
            w_b=np.sum(tf.w_b * loads, -1),
            w_at=np.sum(tf.w_at * loads[..., None, :], -1),
            fractions=tf.fractions,
        )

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
        beta = fourth_root(b4)
        lam = beta[..., None] * ROOTS
        rho = (lam.real > 0).astype(float)
        d0 = exp_derivs(lam, rho, 0.0)
        d1 = exp_derivs(lam, rho, 1.0)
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

    def rhp_poles(
        self, sigma_max: float, omega_max: float, sigma_min: float | None = None, tol: float = 1e-10
    ) -> PoleReport:
        """Poles of u(s) and W_b(s) in the box sigma_min <= Re s <= sigma_max, |Im s| <= omega_max
        (1/s): counted with the argument principle, located by bisecting the box, refined with
        Newton's method on log D. Returns them sorted by real part, with the count."""
        sigma_min = 1e-6 / self.T0 if sigma_min is None else sigma_min
        count = winding_number(self.log_characteristic, sigma_min, sigma_max, -omega_max, omega_max)
        found: list[complex] = []
        locate_zeros(
            self.log_characteristic,
            (sigma_min, sigma_max, -omega_max, omega_max),
            count,
            found,
            tol * max(sigma_max, omega_max),
            depth=0,
        )
        poles = np.array(sorted(found, key=lambda z: (z.real, z.imag)), dtype=np.complex128)
        return PoleReport(poles=poles, count=count, box=(sigma_min, sigma_max, omega_max))


@dataclass
class InverseTF:
    u: np.ndarray  # (..., 3) V per [m, N, N m]
    w_b: np.ndarray  # (..., 3) m per [m, N, N m]
    w_at: np.ndarray  # (..., n, 3) m per [m, N, N m]
    fractions: np.ndarray


@dataclass
class InverseSolution:
    u: np.ndarray
    w_b: np.ndarray
    w_at: np.ndarray  # (..., n)
    fractions: np.ndarray


@dataclass
class ForwardTF:
    tip: np.ndarray  # (..., 3) m per [input, N, N m]
    w_b: np.ndarray
    w_at: np.ndarray  # (..., n, 3)
    root_strain: np.ndarray
    fractions: np.ndarray
    input: str
