"""Fixed-step integration as in De Luca, Lucibello & Ulivi (second-order Runge-Kutta, 1 ms) and a tight reference.

Right-hand sides have the form rhs(t, x) -> (x', aux), where aux (e.g. the torque) is recorded
at the grid points. Desired profiles are piecewise smooth (bang-bang acceleration), so the RK2 is
the midpoint rule: with breakpoints on the grid no stage lands on a jump. The reference
integrates each smooth piece separately with scipy's DOP853.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["Diverged", "rk2", "reference"]


class Diverged(RuntimeError):
    """The simulated state left the divergence bound (unstable zero dynamics, saturation ...)."""

    def __init__(self, t, message):
        super().__init__(f"diverged at t = {t:.4g} s: {message}")
        self.t = t


def rk2(rhs, x0, t, bound=np.inf):
    """Midpoint RK2 on the grid t; returns (X, AUX). Stops early (NaN rows) past `bound`.

    The divergence bound is on the max-norm of x and |aux|; `X[k]` is the state at t[k] and
    `AUX[k]` the aux output of rhs(t[k], X[k]).
    """
    x = np.array(x0, dtype=float)
    xdot, aux = rhs(t[0], x)
    X = np.full((t.size, x.size), np.nan)
    AUX = np.full((t.size,) + np.shape(aux), np.nan)
    for k in range(t.size):
        if k:
            h = t[k] - t[k - 1]
            k1 = xdot  # rhs(t[k-1], x), evaluated with the aux output
            k2, _ = rhs(t[k - 1] + 0.5 * h, x + 0.5 * h * k1)
            x = x + h * k2
            xdot, aux = rhs(t[k], x)
        X[k], AUX[k] = x, aux
        if not (np.all(np.isfinite(x)) and np.max(np.abs(x)) <= bound and np.max(np.abs(aux)) <= bound):
            break
    return X, AUX


def reference(rhs, x0, t, breakpoints=(), rtol=1e-11, atol=1e-13):
    """DOP853 piece by piece between `breakpoints` (the profile's jumps); returns (X, AUX) on t.

    Inside a piece the rhs sees times clipped to the open piece, so a jump is never sampled on
    the wrong side.
    """
    edges = np.unique(np.clip(np.r_[t[0], sorted(breakpoints), t[-1]], t[0], t[-1]))
    x = np.array(x0, dtype=float)
    X = np.empty((t.size, x.size))
    AUX = None
    for a, b in itertools.pairwise(edges):
        eps = 1e-12 * max(1.0, abs(b))

        def f(tt, xx, a=a, b=b, eps=eps):
            return rhs(min(max(tt, a + eps), b - eps), xx)[0]

        mask = (t >= a) & (t <= b)
        t_eval = np.unique(np.r_[t[mask], b])
        sol = solve_ivp(f, (a, b), x, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:  # pragma: no cover - reported, not expected
            raise Diverged(b, sol.message)
        X[mask] = sol.y[:, np.searchsorted(t_eval, t[mask])].T
        x = sol.y[:, -1]
    for k in range(t.size):
        aux = rhs(t[k], X[k])[1]
        if AUX is None:
            AUX = np.empty((t.size,) + np.shape(aux))
        AUX[k] = aux
    return X, AUX
