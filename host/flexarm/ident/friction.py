"""Coulomb friction and the true viscous damping of the carriage from the IDENT run's ramp.

During the ramp the voltage changes slowly (ident.ramp_rate), so the arm moves as one rigid
body and the carriage's force balance is
    g u - M_t a = c_t v + F_c sgn(v)          (sliding, |v| > v_min)
with g = K_tau/(R r_1) and M_t (carriage, beam and payload) from the fit, v and a the carriage's
velocity and acceleration (Savitzky-Golay derivatives of the encoder travel over WINDOW_S), c_t
the total viscous damping and F_c the Coulomb friction. Samples stuck or near a reversal of v
carry no information on F_c and are left out.

The multisine's fit has seen friction too: for the frequency response, Coulomb friction is
nearly a viscous damping (Bussgang: the best linear fit of F_c sgn(v) to v is F_c E|v| / E[v^2]),
so its c_t is c_t + kappa F_c with kappa = E|v| / E[v^2] over the measured periods. That is one
more equation, with the fit's standard error, and it pins c_t when the ramp's velocities span
too little to separate c_t from F_c by themselves. Both are solved together (weighted linear
least squares); the standard errors come from the same normal equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from .log import Samples

__all__ = ["WINDOW_S", "STUCK_S", "BREAK_COUNTS", "Friction", "derivatives", "kappa", "breakaway_volts", "estimate"]

WINDOW_S = 0.1  # Savitzky-Golay window (quadratic) for the carriage's velocity and acceleration
STUCK_S = 0.2  # a carriage whose encoder held one count this long was stuck ...
BREAK_COUNTS = 3  # ... and has broken away when it goes this many counts on


@dataclass
class Friction:
    coulomb_N: float
    coulomb_sigma_N: float
    damping_Ns_per_m: float  # c_t, all the viscous damping on the carriage
    damping_sigma: float
    breakaway_N: float | None  # stiction F_s: g times breakaway_V; None: no slide from a stuck stretch
    breakaway_V: float | None  # median |volts| of the steps after which a stuck carriage moved
    samples: int  # sliding samples used
    v_min: float
    kappa: float
    residual_N: float  # RMS of the ramp's force balance
    note: str = ""


def _window(dt: float) -> int:
    n = int(round(WINDOW_S / dt)) | 1
    return max(n, 5)


def derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Velocity and acceleration of x, and the velocity's noise from one encoder count of
    quantisation (per count: multiply by the count's length)."""
    n = _window(dt)
    v = savgol_filter(x, n, 2, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(x, n, 2, deriv=2, delta=dt, mode="interp")
    c = savgol_coeffs(n, 2, deriv=1, delta=dt)
    return v, a, float(np.linalg.norm(c) / math.sqrt(12.0))


def kappa(v: np.ndarray) -> float:
    """E|v| / E[v^2]: the viscous damping per newton of Coulomb friction the FRF sees."""
    return float(np.mean(np.abs(v)) / np.mean(v * v))


def breakaway_volts(ramp: Samples, count_m: float) -> float | None:
    """The volts at which a stuck carriage breaks away: the median |volts| of the steps after
    which the encoder leaves a count it held for at least STUCK_S and goes BREAK_COUNTS counts
    on without coming back (a count's flicker under the beam's ringing is no breakaway).

    A carriage at rest with the beam at rest has v = a = 0 and no root shear, so the drive's force
    g u is the friction holding it: breakaway where g u passes F_s, u_b = R F_s r_1 / K_tau
    (docs/rig.md). The encoder shows it one count of travel later: on a slow ramp the estimate
    is late by the time the carriage needs for one count (docs/identify.md#friction)."""
    counts = np.rint(ramp.encoder_m / count_m)
    hold = max(int(round(STUCK_S / ramp.period_s)), 1)
    moved = np.nonzero(np.diff(counts) != 0)[0] + 1  # reading i differs from reading i - 1
    u = []
    for i in moved:
        stuck = counts[i - 1]
        if i < hold or np.any(counts[i - hold : i] != stuck):
            continue
        away = np.abs(counts[i:] - stuck)
        far = np.nonzero(away >= BREAK_COUNTS)[0]
        if far.size == 0 or np.any(away[: far[0]] == 0):
            continue
        u.append(abs(float(ramp.volts[i - 1])))
    return float(np.median(u)) if u else None


def estimate(
    ramp: Samples,
    multisine_v: np.ndarray,
    g: float,
    mass: float,
    c_frf: float,
    c_frf_sigma: float,
    count_m: float,
) -> Friction:
    """F_c and c_t from the ramp's samples (module doc). multisine_v: the carriage velocity over
    the measured periods; c_frf, c_frf_sigma: the fit's total viscous damping and its error."""
    dt = ramp.period_s
    v, a, noise_per_count = derivatives(ramp.encoder_m, dt)
    k = kappa(multisine_v)
    v_min = max(100.0 * noise_per_count * count_m, 0.1 * float(np.max(np.abs(v))))
    half = _window(dt) // 2
    sign = np.sign(v)
    flips = np.nonzero(np.diff(sign) != 0)[0]
    near = np.zeros(v.size, bool)
    for i in flips:
        near[max(0, i - half) : i + half + 2] = True
    ends = np.zeros(v.size, bool)
    ends[:half] = ends[-half:] = True  # the filter's ends
    slide = (np.abs(v) > v_min) & ~near & ~ends
    y = g * ramp.volts - mass * a
    n = int(slide.sum())
    if n < 10 or len(np.unique(sign[slide])) < 2:
        return Friction(
            math.nan,
            math.nan,
            c_frf,
            c_frf_sigma,
            None,
            None,
            n,
            v_min,
            k,
            math.nan,
            "the carriage hardly slid during the ramp (breakaway above ident.ramp_peak?): friction not identified",
        )
    A = np.column_stack([v[slide], sign[slide]])
    b = y[slide]
    first, *_ = np.linalg.lstsq(A, b, rcond=None)
    sigma_r = float(np.std(b - A @ first, ddof=2))
    # the ramp's rows weighted by 1/sigma_r, the FRF's c_t row by 1/c_frf_sigma
    rows = np.vstack([A / sigma_r, [1.0 / c_frf_sigma, k / c_frf_sigma]])
    rhs = np.r_[b / sigma_r, c_frf / c_frf_sigma]
    sol, *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    cov = np.linalg.inv(rows.T @ rows)
    c_t, f_c = float(sol[0]), float(sol[1])
    resid = b - A @ sol
    u_b = breakaway_volts(ramp, count_m)
    return Friction(
        f_c,
        float(math.sqrt(cov[1, 1])),
        c_t,
        float(math.sqrt(cov[0, 0])),
        None if u_b is None else g * u_b,
        u_b,
        n,
        v_min,
        k,
        float(np.sqrt(np.mean(resid * resid))),
    )
