"""Two-sided inverse Laplace transforms of band-limited transforms: the trapezoid sum on a fixed
Bromwich line, evaluated on a uniform time grid as one FFT.

For transforms F_k(s) that are analytic in a strip a1 < Re s < a2 around the imaginary axis
(a1 < 0 < a2) apart from a simple pole at s = 0, and that decay like a Gaussian along the line
(band-limited: F = G exp((s/omega_c)^2) with G of at most sub-exponential growth), e.g. the
bounded inverse of a non-minimum-phase system whose input must step to a new static value.

Method
------
1. **The pole at s = 0.** Its residue c_k = (1/2 pi i) oint F_k ds is taken by the trapezoid rule
   on a circle |s| = rho (geometric convergence, (rho/d)^n for the nearest other singularity at
   distance d; rho is 1/20 of the strip's half-width and at most 0.1/|tau| for the delays tau,
   so F s is nearly constant on the circle and nothing cancels; a second circle of radius rho/2
   catches a singularity inside), and c_k exp((s/omega_c)^2 - tau s)/s is subtracted. That term
   is entire but for the same pole and its inverse is exactly c_k Phi((t - tau)/s_g), the step at
   tau smoothed by the Gaussian of std s_g = sqrt(2)/omega_c, added back in time. The remainder
   R_k is analytic in the whole strip and its two-sided inverse r_k decays at both ends: like
   exp(a2 (t - t_first)) before the first event of the task (the anticausal part of the
   right-half-plane poles) and like exp(a1 (t - t_last)) after the last one.
2. **The line.** r_k(t) = (1/2 pi) int R_k(sigma + i w) e^{(sigma + i w) t} dw for any sigma in
   the strip. Trapezoid rule with step h, nodes w_n = n h, n = 0..M, folded onto w >= 0 by
   F(conj s) = conj F(s):  r_h(t) = (h/pi) e^{sigma t} Re[R_0/2 + sum_n R_n e^{i n h t}].
   Poisson summation makes the rule's error exact: with P = 2 pi/h,
       r_h(t) - r(t) = sum_{k != 0} e^{-sigma k P} r(t + k P),
   i.e. the copies of the two-sided signal one period later and earlier. The period is chosen
   longer than the time window plus the support of r (events widened by ln(1/tol)/a2 before and
   ln(1/tol)/|a1| after, plus 8 s_g), so the copies land where r has decayed. sigma is small and
   positive (sigma = min(a2/10, 1/P_0), P_0 that span): it keeps the round-off factor
   e^{sigma t} near 1 and stays off the removed pole, where F and the subtracted term would
   both be infinite.
3. **One FFT.** On a uniform grid t_j = t_0 + j dt with P = N dt, e^{i n h t_j} =
   e^{i n h t_0} e^{2 pi i n j / N}: the sum is one inverse FFT of length N of the coefficients
   folded modulo N (nodes above the grid's Nyquist frequency alias exactly onto it). Other
   times use a direct sum (blocked matrix products).

Error estimates (reported per transform, absolute, over the requested times)
--------------------------------------------------------------------------
* aliasing: the sum is computed with period 2 P and with period P (every other node); their
  difference is the odd (k = +-1, +-3, ...) copies of the P sum, and bounds the error of the
  2 P result, whose copies lie a whole period further out. If it exceeds tol, the period is
  doubled again (new nodes between the old ones).
* truncation: (h/pi) e^{sigma t} times the sum of |R_n| over the top band [W - omega_c, W] of
  the nodes; the cut-off W starts at `cover` omega_c and grows by omega_c until that is below
  tol. Beyond W the Gaussian shrinks each further band by at least e^{-(2 cover - 1)} (e^{-11}
  for the default cover = 6) against G's sub-exponential growth, so the top band bounds the
  rest of the tail.
* round-off: eps (h/pi) e^{sigma t} sum_n |R_n| (the size of what cancels).
* residue check: the residues at 0 from the two circles differ by ~eps |c| unless another
  singularity lies inside; above tol the strip is wrong, nothing is refined and the tolerance
  counts as missed.

tol is relative to each transform's largest value on the requested times.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["residue_at_zero", "smoothed_step", "trapezoid_sum", "invert_fft"]

_EPS = np.finfo(float).eps


def _values(F: Callable, s: np.ndarray, ncols: int | None = None) -> np.ndarray:
    """F on the 1-D node array s as an (len(s), K) complex array, checked finite."""
    val = np.asarray(F(s))
    if val.ndim == 1:
        val = val[:, None]
    if val.shape[0] != s.shape[0] or val.ndim != 2 or (ncols is not None and val.shape[1] != ncols):
        raise ValueError(f"F returned shape {val.shape} for {s.shape[0]} nodes")
    val = val.astype(complex, copy=False)
    if not np.all(np.isfinite(val)):
        bad = ~np.all(np.isfinite(val), axis=1)
        raise ValueError(f"F is not finite at {int(bad.sum())} node(s), first at s = {s[bad][0]:.6g}")
    return val


def residue_at_zero(F: Callable, radius: float, n: int = 32):
    """Residues at s = 0 of the transforms F returns, by the trapezoid rule on |s| = radius and
    on |s| = radius/2 (n nodes each). Returns (residues from the larger circle, |difference|):
    the difference is ~0 when the pole at 0 is the only singularity inside the larger circle."""
    theta = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    out = []
    for r in (radius, 0.5 * radius):
        s = r * np.exp(1j * theta)
        out.append(np.mean(_values(F, s) * s[:, None], axis=0))
    return out[0].real, np.abs(out[0] - out[1]) + np.abs(out[0].imag)


def smoothed_step(t, tau: float, omega_c: float):
    """Inverse of exp((s/omega_c)^2 - tau s)/s: Phi((t - tau)/s_g), s_g = sqrt(2)/omega_c."""
    from scipy.special import ndtr

    return ndtr((np.asarray(t, dtype=float) - tau) * omega_c / math.sqrt(2.0))


def _uniform(t: np.ndarray):
    """(t0, dt) when t is 1-D, increasing and equally spaced to round-off, else None."""
    if t.ndim != 1 or t.size < 2:
        return None
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0:
        return None
    grid = t[0] + dt * np.arange(t.size)
    if np.max(np.abs(grid - t)) > 1e-12 * max(abs(t[0]), abs(t[-1]), dt):
        return None
    return float(t[0]), float(dt)


def trapezoid_sum(
    values: np.ndarray, h: float, sigma: float, t: np.ndarray, grid: tuple[float, float] | None = None
) -> np.ndarray:
    """(h/pi) e^{sigma t} Re[v_0/2 + sum_{n>=1} v_n e^{i n h t}] for each column of values
    (nodes w_n = n h, n = 0..M). Returns shape (K, len(t)).

    grid = (t0, dt) says t = t0 + j dt; when 2 pi/(h dt) is an integer N the sum is one
    inverse FFT of length N (values folded modulo N), otherwise a direct blocked sum."""
    v = np.array(values, dtype=complex)
    v[0] *= 0.5
    m, k = v.shape
    n_fft = None
    if grid is not None:
        t0, dt = grid
        ratio = 2.0 * np.pi / (h * dt)
        if abs(ratio - round(ratio)) < 1e-9 * ratio and round(ratio) >= t.size:
            n_fft = int(round(ratio))
    if n_fft is not None:
        c = v * np.exp(1j * h * t0 * np.arange(m))[:, None]
        pad = (-m) % n_fft
        folded = np.concatenate([c, np.zeros((pad, k), complex)]).reshape(-1, n_fft, k).sum(axis=0)
        s = np.fft.ifft(folded, axis=0)[: t.size].real * n_fft  # (len t, K)
        tt = t0 + dt * np.arange(t.size)
    else:
        b = max(1, int(math.isqrt(m)))
        blocks = -(-m // b)
        padded = np.concatenate([v, np.zeros((blocks * b - m, k), complex)]).reshape(blocks, b, k)
        vb = padded.transpose(1, 0, 2).reshape(b, blocks * k)  # [r, (j, col)]
        tt = np.asarray(t, dtype=float).ravel()
        s = np.empty((tt.size, k))
        r = np.arange(b)
        j = np.arange(blocks) * b
        for i in range(0, tt.size, 1024):
            theta = h * tt[i : i + 1024, None]
            inner = (np.exp(1j * theta * r) @ vb).reshape(-1, blocks, k)
            s[i : i + 1024] = np.einsum("tj,tjk->tk", np.exp(1j * theta * j), inner).real
    return (h / np.pi * np.exp(sigma * tt)[:, None] * s).T


def invert_fft(
    F: Callable,
    t,
    *,
    strip: tuple[float, float],
    events: tuple[float, float],
    omega_c: float,
    pole_at_zero: bool = True,
    step_time: float | None = None,
    tol: float = 1e-12,
    cover: float = 6.0,
    max_nodes: int = 2**22,
):
    """Two-sided inverses of the band-limited transforms F(s) -> (len(s), K) at the times t.

    strip: (a1, a2), a1 < 0 < a2: F is analytic there except for a simple pole at 0 (if
    pole_at_zero). a2 is the first singularity right of the axis (the anticausal decay rate),
    |a1| the decay rate after the last event (a guess is fine: the aliasing estimate checks it).
    events: (t_first, t_last), where the transforms' delays start and end; step_time: where the
    subtracted step sits (default t_last). omega_c: the band limit exp((s/omega_c)^2).
    tol: relative target of the estimates; cover: first cut-off in units of omega_c; max_nodes:
    budget of line nodes (when it stops the refinement, info["tolerance_met"] is False).
    Returns (f of shape (K, len(t)), info) with the line, the node counts and the error
    estimates (absolute, per transform; see the module docstring).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("t must be a non-empty 1-D array of finite times")
    a1, a2 = (float(x) for x in strip)
    if not (a1 < 0.0 < a2):
        raise ValueError(f"strip ({a1:g}, {a2:g}) must contain the imaginary axis")
    if not (omega_c > 0 and math.isfinite(omega_c)):
        raise ValueError(f"omega_c must be finite and > 0, got {omega_c!r}")
    t_first, t_last = float(min(events)), float(max(events))
    tau = t_last if step_time is None else float(step_time)
    grid = _uniform(t)
    calls = [0]

    def evaluate(s):
        calls[0] += s.size
        return _values(F, s)

    # 1. pole at 0: residue, removed with the smoothed step at tau
    if pole_at_zero:
        # small against the other singularities (the rule's error goes like (rho/d)^32) and
        # against the delays: on |s| = rho the factors e^{-tau s} reach e^{|tau| rho}
        span = max(abs(t_first), abs(t_last), abs(tau), 1e-300)
        radius = min(0.05 * min(a2, -a1), 0.1 / span, 0.01 * omega_c)
        res0, res_check = residue_at_zero(evaluate, radius)
    sg = math.sqrt(2.0) / omega_c

    def remainder(s):
        val = evaluate(s)
        if pole_at_zero:
            with np.errstate(over="ignore", invalid="ignore"):
                g = np.exp((s / omega_c) ** 2 - tau * s) / s
            val = val - g[:, None] * res0[None, :]
        return val

    # 2. period from the support of the remainder and the window
    log_tol = math.log(1.0 / tol) + 2.0
    lo = min(float(t.min()), t_first - log_tol / a2 - 8 * sg)
    hi = max(float(t.max()), t_last + log_tol / -a1 + 8 * sg, tau + 8 * sg)
    p0 = hi - lo
    if grid is not None:
        import scipy.fft

        n0 = scipy.fft.next_fast_len(max(int(math.ceil(p0 / grid[1] - 1e-9)), t.size))
        p0 = n0 * grid[1]
    sigma = min(0.1 * a2, 1.0 / p0)

    # 3. nodes w_n = n h on [0, W], h = pi/p0 (period 2 p0); W grows until the top band is small
    h = np.pi / p0
    w_max = cover * omega_c
    m = int(math.ceil(w_max / h))
    vals = remainder(sigma + 1j * h * np.arange(m + 1))
    while True:
        f_fine = trapezoid_sum(vals, h, sigma, t, grid)
        f_coarse = trapezoid_sum(vals[::2], 2 * h, sigma, t, grid)
        scale = np.maximum(np.max(np.abs(f_fine), axis=1), 1e-300)
        alias = np.max(np.abs(f_fine - f_coarse), axis=1)
        weight = h / np.pi * math.exp(sigma * float(t.max()))
        top = h * np.arange(vals.shape[0]) >= h * (vals.shape[0] - 1) - omega_c
        trunc = weight * np.abs(vals[top]).sum(axis=0)
        if pole_at_zero:
            f_fine = f_fine + res0[:, None] * smoothed_step(t, tau, omega_c)[None, :]
            scale = np.maximum(np.max(np.abs(f_fine), axis=1), 1e-300)
        bad_alias = bool(np.any(alias > tol * scale))
        bad_trunc = bool(np.any(trunc > tol * scale))
        bad_residue = pole_at_zero and bool(np.any(res_check > tol * scale))
        if not (bad_alias or bad_trunc) or bad_residue:  # a wrong strip: refining cannot help
            break
        grow = vals.shape[0] * (2 if bad_alias else 1) * (1.2 if bad_trunc else 1)
        if grow > max_nodes:
            break
        if bad_alias:  # halve h: period 4 p0; the old nodes are the even ones
            p0 *= 2.0
            h /= 2.0
            new = remainder(sigma + 1j * h * np.arange(1, 2 * vals.shape[0] - 1, 2))
            merged = np.empty((2 * vals.shape[0] - 1, vals.shape[1]), complex)
            merged[0::2], merged[1::2] = vals, new
            vals = merged
        if bad_trunc:  # one more band of omega_c
            m_old = vals.shape[0]
            m_new = int(math.ceil((h * (m_old - 1) + omega_c) / h))
            vals = np.concatenate([vals, remainder(sigma + 1j * h * np.arange(m_old, m_new + 1))])
    roundoff = _EPS * h / np.pi * math.exp(sigma * float(t.max())) * np.abs(vals).sum(axis=0)
    info = {
        "sigma_per_s": sigma,
        "h_rad_per_s": h,
        "period_s": 2 * np.pi / h,
        "cutoff_rad_per_s": h * (vals.shape[0] - 1),
        "line_nodes": int(vals.shape[0]),
        "nodes": int(calls[0]),
        "fft": grid is not None,
        "strip_per_s": [a1, a2],
        "support_s": [lo, hi],
        "alias_estimate": alias,
        "truncation_estimate": trunc,
        "roundoff_estimate": roundoff,
        "scale": scale,
        "tolerance_met": not (bad_alias or bad_trunc or bad_residue),
    }
    if pole_at_zero:
        info.update({"residue_at_zero": res0, "residue_check": res_check, "step_time_s": tau})
    return f_fine, info
