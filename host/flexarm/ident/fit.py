"""Grey-box fit of the exact model to the measured responses: which physical parameters the
IDENT run can fix, the weighted nonlinear least squares, the standard errors, and the names
of the parameters the data cannot tell apart.

Model. The run's samples are the readings at the control instants t_k and the volts held over
[t_k, t_k+1) (log.py). For a held input the sampled response at a line w is
H_d(w) = sum_m H(i w_m) sinc(w_m T / 2) exp(-i w_m (T/2 + tau)), w_m = w + 2 pi m / T, with H the
exact Laplace-domain transfer functions per volt of the carriage travel and the root strain
(flexarm.beam.RackArm.forward_tf, input "voltage") and tau a sensor delay (a nuisance
parameter, 0 on a lockstep bus). The sum runs over |m| <= IMAGES: the images of the hold fall
off like (w / w_s)^2 (1 / pi m); with two of them the truncation is below 1e-5 of |H_d| up to a
quarter of the loop rate (the config's bound on ident.f_max).

What the data fix. Volts in, carriage travel and root strain out. Divide the carriage equation
(docs/inverse-dynamics.md) by the force per volt g = K_tau/(R r_1):
(M_e/g) x'' + (c_t/g) x' - (1/g) S = u, with M_e = M_0 + J_m1/r_1^2 + J_m2/r_2^2 the carriage's
mass, c_t = c_s + eps_1/r_1^2 + eps_2/r_2^2 + K_tau K_b/(R r_1^2) all the viscous damping on it
and S the beam's shear at the root. S is in newtons given the beam (EI, rho A, c, M_p, J_p), so
the beam sets the scale of g:
- fixed: g, i.e. K_tau/R (r_1 is geometry: it also scales the encoder), M_e and c_t; and the
  beam's EI (rho A, width and thickness are measured: were all masses, stiffnesses and g scaled
  by one factor the responses would not change, so one of them must be known), its
  Kelvin-Voigt time c, the payload's M_p and J_p;
- not apart: R, K_tau and K_b alone (only K_tau/R, and K_tau K_b/R inside c_t); the back-EMF
  damping K_tau K_b/(R r_1^2) from c_s and the frictions eps_1, eps_2 (all act on the carriage's
  velocity); the carriage M_0 from the reflected J_m1, J_m2 (all act on its acceleration).
The config records them as torque_constant (R kept, K_tau/R fitted), carriage.mass (the
reflected inertias kept) and carriage.rack_damping (K_b and the eps kept): only the fitted
fields change. `identifiability` measures the same thing numerically: the part of each fixed
field's Jacobian column that the fitted columns cannot express.

Fit. scipy.optimize.least_squares (trust region reflective) on the logarithms of the
parameters (bounded to a factor of 20 around the design), residuals (H_d - H) / sigma at every
line kept (frf.py), real and imaginary parts, both channels. Standard errors from the Jacobian
at the solution: cov = s^2 (J^T J)^-1 with s^2 the residual variance per degree of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .. import beam
from ..config import ConfigNode
from .frf import CHANNELS, FRF

__all__ = [
    "IMAGES",
    "FITTED",
    "FIXED",
    "LOG_BOUND",
    "DELAY_STEPS_MAX",
    "Fit",
    "design_values",
    "arm_of",
    "model_frf",
    "fit",
    "identifiability",
]

IMAGES = 2
#: The fitted fields (config names): what the IDENT data fix (module doc).
FITTED = (
    "beam.youngs_modulus",
    "beam.kelvin_voigt",
    "payload.mass",
    "payload.inertia",
    "carriage.mass",
    "carriage.rack_damping",
    "motor.torque_constant",
)
#: Fields the fit keeps at the design: measured, or not apart from the fitted ones.
FIXED = (
    "beam.density",
    "beam.width",
    "beam.thickness",
    "beam.length",
    "motor.resistance",
    "motor.back_emf_constant",
    "motor.rotor_inertia",
    "motor.shaft_inertia",
    "motor.rotor_friction",
    "motor.shaft_friction",
    "motor.inductance",
)
LOG_BOUND = math.log(20.0)  # each parameter within a factor of 20 of its design value
DELAY_STEPS_MAX = 5.0  # the sensor delay within five loop periods


def design_values(cfg) -> dict[str, float]:
    """Every field the model reads, from the design config (dotted names)."""
    out = {}
    for sec in ("beam", "payload", "carriage", "motor"):
        for k, v in cfg[sec].to_dict().items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                out[f"{sec}.{k}"] = float(v)
    return out


def arm_of(values: dict[str, float]) -> beam.RackArm:
    """The exact model of a set of field values (no validation: the fit's inner loop)."""
    data: dict[str, dict] = {"inverse": {"input": "voltage"}}
    for name, v in values.items():
        sec, key = name.split(".")
        data.setdefault(sec, {})[key] = v
    return beam.RackArm.from_config(ConfigNode(data), input="voltage")


def model_frf(arm: beam.RackArm, freq: np.ndarray, dt: float, delay: float = 0.0) -> dict[str, np.ndarray]:
    """H_d per volt at `freq` (Hz) of the sampled carriage travel and root strain (module doc)."""
    w = 2 * np.pi * np.asarray(freq, dtype=float)
    ws = 2 * np.pi / dt
    wm = (w[None, :] + ws * np.arange(-IMAGES, IMAGES + 1)[:, None]).ravel()
    tf = arm.forward_tf(1j * wm, input="voltage")
    hold = np.sinc(wm * dt / (2 * np.pi)) * np.exp(-1j * wm * (0.5 * dt + delay))
    shape = (2 * IMAGES + 1, w.size)
    return {
        "encoder": (tf.w_b[:, 0] * hold).reshape(shape).sum(axis=0),
        "strain": (tf.root_strain[:, 0] * hold).reshape(shape).sum(axis=0),
    }


@dataclass
class Fit:
    """The fitted fields (SI), their standard errors, and how the fit went."""

    values: dict[str, float]  # FITTED -> value
    sigma: dict[str, float]  # FITTED -> 1-sigma
    design: dict[str, float]
    delay_s: float
    delay_sigma_s: float
    correlation: np.ndarray  # of the fitted parameters (and the delay, last)
    chi2_per_dof: float
    dof: int
    nfev: int
    status: int
    message: str
    lines_used: dict[str, int]
    model: dict[str, np.ndarray] = field(default_factory=dict)  # H_d at the lines, fitted
    fixed: dict[str, float] = field(default_factory=dict)  # FIXED -> design value
    jacobian: np.ndarray | None = None
    residual_scale: np.ndarray | None = None


def _scales(design: dict[str, float]) -> dict[str, float]:
    """The log-parameters' reference: the design value, or a typical size where it is 0."""
    rhoA = design["beam.density"] * design["beam.width"] * design["beam.thickness"]
    typical = {
        "beam.kelvin_voigt": 1e-4,
        "payload.mass": 0.1 * rhoA * design["beam.length"],
        "payload.inertia": 0.1 * rhoA * design["beam.length"] ** 3,
        "carriage.rack_damping": 0.1,
    }
    return {n: design[n] if design[n] > 0 else typical.get(n, 1.0) for n in FITTED}


def _residuals(frf: FRF, dt: float):
    used = {ch: frf.used[ch] for ch in CHANNELS}
    H = {ch: frf.H[ch][used[ch]] for ch in CHANNELS}
    # sigma is the std of the complex error: sigma / sqrt(2) per real and imaginary part
    w = {ch: np.sqrt(2.0) / frf.sigma[ch][used[ch]] for ch in CHANNELS}

    def residual(values: dict[str, float], delay: float) -> np.ndarray:
        m = model_frf(arm_of(values), frf.freq, dt, delay)
        parts = []
        for ch in CHANNELS:
            d = (m[ch][used[ch]] - H[ch]) * w[ch]
            parts += [d.real, d.imag]
        return np.concatenate(parts)

    return residual


def fit(cfg, frf: FRF, dt: float, progress=None) -> Fit:
    """Fit FITTED (and the sensor delay) to `frf`, starting from the design `cfg`."""
    design = design_values(cfg)
    scale = _scales(design)
    residual = _residuals(frf, dt)
    names = list(FITTED)

    def unpack(theta):
        values = dict(design)
        for n, th in zip(names, theta[:-1]):
            values[n] = scale[n] * math.exp(th)
        return values, theta[-1] * dt

    def fun(theta):
        values, delay = unpack(theta)
        if progress:
            progress()
        return residual(values, delay)

    theta0 = np.array([math.log(design[n] / scale[n]) if design[n] > 0 else 0.0 for n in names] + [0.0])
    lo = np.r_[theta0[:-1] - LOG_BOUND, 0.0]
    hi = np.r_[theta0[:-1] + LOG_BOUND, DELAY_STEPS_MAX]
    theta0[-1] = 1e-3  # inside the bounds
    sol = least_squares(fun, theta0, bounds=(lo, hi), method="trf", x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    values, delay = unpack(sol.x)
    J = sol.jac
    dof = max(1, sol.fun.size - sol.x.size)
    s2 = 2.0 * sol.cost / dof
    cov = np.linalg.pinv(J.T @ J) * s2
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(np.where(sd > 0, sd, 1.0), np.where(sd > 0, sd, 1.0))
    fitted = {n: values[n] for n in names}
    sigma = {n: values[n] * sd[i] for i, n in enumerate(names)}  # d p = p d(log p)
    return Fit(
        values=fitted,
        sigma=sigma,
        design={n: design[n] for n in names},
        delay_s=float(delay),
        delay_sigma_s=float(sd[-1] * dt),
        correlation=corr,
        chi2_per_dof=float(s2),
        dof=int(dof),
        nfev=int(sol.nfev),
        status=int(sol.status),
        message=str(sol.message),
        lines_used={ch: int(frf.used[ch].sum()) for ch in CHANNELS},
        model=model_frf(arm_of(values), frf.freq, dt, delay),
        fixed={n: design[n] for n in FIXED if n in design},
        jacobian=J,
    )


def identifiability(cfg, frf: FRF, dt: float, result: Fit) -> list[dict]:
    """For every FIXED field: the fraction of its (log-scale) Jacobian column at the solution
    that the fitted columns cannot express (0: it only moves the response as a combination of
    the fitted parameters does, so the data cannot tell it apart), and the fitted field it
    aliases with most. Fields that are 0 in the design have no log-scale column (reported so)."""
    values = design_values(cfg)
    values.update(result.values)
    residual = _residuals(frf, dt)
    base = residual(values, result.delay_s)
    J = result.jacobian
    assert J is not None
    Q, _ = np.linalg.qr(J)
    out = []
    h = 1e-6
    for name in FIXED:
        v = values.get(name, 0.0)
        if v == 0.0:
            out.append({"field": name, "design": 0.0, "unexplained": None, "aliases": None, "note": "0 in the design"})
            continue
        bumped = dict(values)
        bumped[name] = v * math.exp(h)
        col = (residual(bumped, result.delay_s) - base) / h
        norm = float(np.linalg.norm(col))
        if norm == 0.0:
            out.append({"field": name, "design": v, "unexplained": None, "aliases": None, "note": "no effect"})
            continue
        rest = col - Q @ (Q.T @ col)
        coef = np.linalg.lstsq(J, col, rcond=None)[0][: len(FITTED)]
        out.append(
            {
                "field": name,
                "design": v,
                "unexplained": float(np.linalg.norm(rest) / norm),
                "aliases": FITTED[int(np.argmax(np.abs(coef)))],
                "note": "",
            }
        )
    return out
