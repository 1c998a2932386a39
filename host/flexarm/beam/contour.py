"""How the Bromwich integral of the inverse is evaluated: the fixed line (as one FFT or refined)
or Hosono's series.

Band limit and contour. With Kelvin-Voigt damping |u(i w)| per tip metre grows like
exp(0.92 (w T0/eta)^(1/4)), faster than any power, so the exact inverse of a move with jumps in
acceleration does not exist; `inverse_dynamics` multiplies the task transforms by the entire
function exp((s/w_c)^2) (a Gaussian smoothing of the task, `cfg.inverse.bandwidth`). The time
signals then come from the fixed line Re s = sigma between 0 and the first RHP pole (two-sided;
by default its trapezoid sum over the grid as one FFT, `flexarm.fftline`, else refined by
`flexarm.laplace.invert_line`) or from Hosono's series on Re s = a/t (causal: right only where
no RHP pole crossing matters, see `choose_contour`); they give the same function where they apply.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .task import band_limit

__all__ = ["choose_contour", "hosono_terms_for", "pole_residues"]


def pole_residues(fun: Callable, poles, radius_rel: float = 1e-4, n: int = 32):
    """Residues of fun at simple poles, by the trapezoidal rule on a small circle."""
    poles = np.asarray(poles, dtype=complex)
    if poles.size == 0:
        return np.zeros(0, dtype=complex)
    theta = 2 * np.pi * (np.arange(n) + 0.5) / n
    r = radius_rel * np.abs(poles)[:, None] * np.exp(1j * theta)[None, :]
    return np.mean(fun(poles[:, None] + r) * r, axis=1)


def choose_contour(cfg, poles, residues, tol_V: float | None = None) -> dict:
    """Pick how to evaluate the Bromwich integral ("auto" is "fft") and report the RHP poles
    (docs/design.md#the-tip-is-non-minimum-phase):

    "fft": the fixed line Re s = sigma in the strip 0 < Re s < Re s_1, its trapezoid sum over
    the time grid as one FFT (`flexarm.fftline`, error estimated and checked there).
    Hosono's line sits at Re s = a/t. At times t < a / Re(s_k) it passes right of the pole s_k
    and adds a causal term of size up to |Res_k| e^a, absent from the bounded (two-sided)
    inverse; when that bound exceeds tol_V (default 1e-5 of the supply) a forced "hosono" gets
    a warning. "line": the same strip with `flexarm.laplace.invert_line` (refined node by node,
    one evaluation per output)."""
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
        choice = "fft"
    out = {
        "kind": choice,
        "requested": cfg.inverse.contour,
        "hosono_a": a,
        "terms": cfg.inverse.terms,
        "pole_crossing_bound_V": bound,
        "tolerance_V": tol_V,
        "first_rhp_pole_per_s": s1 if math.isfinite(s1) else None,
        "bandwidth_Hz": cfg.inverse.bandwidth,
        "smoothing_std_s": math.sqrt(2.0) / band_limit(cfg),
    }
    if choice == "line":
        out["sigma_per_s"] = sigma
    elif choice == "hosono" and bound > tol_V:
        out["warning"] = (
            f"Hosono's line crosses RHP poles while they matter (bound {bound:.3g} V > "
            f"{tol_V:.3g} V): the result holds an unbounded causal part; use contour = auto or line"
        )
    return out


def hosono_terms_for(t, omega_c: float, minimum: int, cover: float = 4.5) -> np.ndarray:
    """Hosono series length per time: the nodes s_n = (a + i(n - 1/2) pi)/t must reach
    |Im s| = cover * omega_c, where the band limit is down to exp(-cover^2) (4.5: 2e-9); never
    fewer than `minimum` (cfg.inverse.terms). Rounded up to multiples of 100 (fewer calls)."""
    need = np.ceil(cover * omega_c * np.asarray(t, dtype=float) / math.pi / 100.0) * 100
    return np.maximum(need, minimum).astype(int)
