"""Zeros of an analytic function in a box: argument principle and Newton refinement.

Poles. The inverse transfer functions (u and W_b per desired tip metre, per tip newton, per tip
newton-metre) all share one denominator: the characteristic function D(s) = det of the inverse
problem in the Krylov basis (entire in the right half plane). Its right-half-plane zeros are the
non-minimum-phase zeros of the tip: a bounded inverse must be two-sided there. `rhp_poles`
counts them with the argument principle on a box and refines them with Newton's method.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["PoleReport", "winding_number", "locate_zeros"]


@dataclass
class PoleReport:
    poles: np.ndarray  # complex, 1/s
    count: int  # zeros of D counted by the argument principle in the box
    box: tuple  # (sigma_min, sigma_max, omega_max), 1/s


def winding_number(logf: Callable, x0, x1, y0, y1, n0: int = 64) -> int:
    """Number of zeros of exp(logf) inside the rectangle, by summing phase increments along its
    boundary; segments whose phase step exceeds 0.4 rad are subdivided."""
    corners = [complex(x0, y0), complex(x1, y0), complex(x1, y1), complex(x0, y1), complex(x0, y0)]
    total = 0.0
    for a, b in itertools.pairwise(corners):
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
        d = lp - lm  # log(D(z+h)/D(z-h)), principal branch
        dlog = (d.real + 1j * np.angle(np.exp(1j * d.imag))) / (2 * h)  # D'/D
        if not np.isfinite(dlog) or dlog == 0:
            return None
        step = 1.0 / dlog
        z = z - step
        if abs(step) < tol:
            return z
        h = max(min(h, 1e-2 * abs(step)), 1e-12 * max(abs(z), 1.0))
    return None


def locate_zeros(logf, box, count, out, tol, depth):
    """Bisect the box until each part holds one zero, then refine it with Newton's method."""
    x0, x1, y0, y1 = box
    if count <= 0:
        return
    if (count == 1 and depth > 0) or depth > 40:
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
    first = winding_number(logf, *parts[0])
    locate_zeros(logf, parts[0], first, out, tol, depth + 1)
    locate_zeros(logf, parts[1], count - first, out, tol, depth + 1)
