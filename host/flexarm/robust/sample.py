"""Points of the campaign: the unit cube mapped through each uncertain field's distribution.

Every point is a vector u in [0, 1]^d (d uncertain fields, in name order) and its values are the
inverse cumulative distributions of u's components:

* uniform: lo + u (hi - lo); an int field: lo + floor(u (hi - lo + 1)), hi at u = 1;
* log-uniform: lo (hi / lo)^u;
* normal truncated to [lo, hi]: mean + sd Phi^-1(Phi(a) + u (Phi(b) - Phi(a))), a, b the bounds
  in standard units (u = 0 and 1 give lo and hi exactly).

So Monte Carlo (u uniform), the corners of the box (u in {0, 1}^d), a Latin hypercube and the
local search of the worst points all work in one space. Sample i of the Monte Carlo is drawn
from a generator seeded by (seed, i) alone: a point does not depend on which others ran, in
what order, or on which worker, and a resumed campaign redraws the same ones.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy import special

__all__ = ["values_of", "mc_point", "corner_points", "lhs_points", "pattern_neighbours"]

LHS_STREAM = 0x1A5  # the Latin hypercube's generator: (seed, LHS_STREAM, 0), apart from the samples'


def values_of(vary: dict, u) -> dict:
    """{name: value} of the unit-cube point u (one component per field of `vary`, in its order)."""
    out: dict[str, float | int] = {}
    for (name, d), x in zip(vary.items(), np.clip(np.asarray(u, float), 0.0, 1.0)):
        lo, hi = float(d["lo"]), float(d["hi"])
        if d["type"] == "int":
            out[name] = int(min(lo + np.floor(x * (hi - lo + 1.0)), hi))
            continue
        if d["dist"] == "uniform":
            v = float(lo + x * (hi - lo))
        elif d["dist"] == "loguniform":
            v = lo * (hi / lo) ** x
        else:  # truncated normal
            a, b = special.ndtr((lo - d["mean"]) / d["sd"]), special.ndtr((hi - d["mean"]) / d["sd"])
            v = d["mean"] + d["sd"] * float(special.ndtri(a + x * (b - a))) if b > a else lo
        out[name] = float(min(max(v, lo), hi))  # the ends exactly, whatever the rounding
    return out


def mc_point(seed: int, i: int, d: int) -> np.ndarray:
    """Monte Carlo sample i: uniform in the unit cube, from a generator of (seed, i) alone."""
    return np.random.default_rng([seed, i]).random(d)


def corner_points(d: int) -> list[np.ndarray]:
    """The 2^d corners of the unit cube."""
    return [np.array(c, float) for c in itertools.product((0.0, 1.0), repeat=d)]


def lhs_points(seed: int, m: int, d: int) -> list[np.ndarray]:
    """A Latin hypercube of m points: each field's range cut in m equal strata, one point in
    each, the strata of the fields paired at random."""
    if m <= 0:
        return []
    rng = np.random.default_rng([seed, LHS_STREAM, 0])
    u = np.empty((m, d))
    for j in range(d):
        u[:, j] = (rng.permutation(m) + rng.random(m)) / m
    return [row for row in u]


def pattern_neighbours(u, step: float) -> list[np.ndarray]:
    """The 2 d points a step up and down each coordinate from u, kept within the cube (a point
    already at a face is not moved out of it, so the list may repeat u: the caller skips those)."""
    u = np.asarray(u, float)
    out = []
    for j in range(len(u)):
        for sgn in (1.0, -1.0):
            v = u.copy()
            v[j] = min(max(v[j] + sgn * step, 0.0), 1.0)
            out.append(v)
    return out
