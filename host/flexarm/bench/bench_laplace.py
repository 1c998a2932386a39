"""Benchmark of flexarm.laplace against mpmath.invertlaplace (talbot, dehoog, stehfest).

Same transforms, same error measure (max |error| / max |f| on the points used). flexarm runs on
3000 points in [0.01, 3] s, mpmath (slow, arbitrary precision) on 30 of them; times are per point.
Goals: on smooth transforms, equal or better accuracy than Talbot at >= 1000x less time per
point; on the delayed seed trajectory, better accuracy than every mpmath method.
"""

from __future__ import annotations

import math
import time

import mpmath
import numpy as np
from scipy import special

from flexarm import laplace

N_OURS, N_MP = 3000, 30
MP_METHODS = ("talbot", "dehoog", "stehfest")
# Talbot again at reduced working precision, where its accuracy comes down to ours (~1e-10):
# the fair "equal accuracy" time comparison (at mpmath's default 15 digits it is more accurate)
LOW_DPS = 7


def _seed_f(t):
    return 2 * (np.maximum(t - 0.5, 0) ** 2 - 2 * np.maximum(t - 1, 0) ** 2 + np.maximum(t - 1.5, 0) ** 2)


SEED_TERMS = [(0.5, lambda s: 4 / s ** 3), (1.0, lambda s: -8 / s ** 3), (1.5, lambda s: 4 / s ** 3)]

# name, numpy F, mpmath F, exact f, smooth?
CASES = [
    ("1/(s+1)", lambda s: 1 / (s + 1), lambda s: 1 / (s + 1), lambda t: np.exp(-t), True),
    ("1/((s+.5)^2+4)", lambda s: 1 / ((s + 0.5) ** 2 + 4), lambda s: 1 / ((s + 0.5) ** 2 + 4),
     lambda t: np.exp(-0.5 * t) * np.sin(2 * t) / 2, True),
    ("1/s^3", lambda s: 1 / s ** 3, lambda s: 1 / s ** 3, lambda t: t ** 2 / 2, True),
    ("s^-1/2", lambda s: 1 / np.sqrt(s), lambda s: 1 / mpmath.sqrt(s), lambda t: 1 / np.sqrt(np.pi * t), True),
    ("exp(-sqrt s)", lambda s: np.exp(-np.sqrt(s)), lambda s: mpmath.exp(-mpmath.sqrt(s)),
     lambda t: np.exp(-1 / (4 * t)) / (2 * np.sqrt(np.pi) * t ** 1.5), True),
    ("arctan(1/s)", lambda s: np.arctan(1 / s), lambda s: mpmath.atan(1 / s), lambda t: np.sin(t) / t, True),
    ("1/sqrt(s^2+1)", lambda s: 1 / np.sqrt(s ** 2 + 1), lambda s: 1 / mpmath.sqrt(s ** 2 + 1),
     lambda t: special.j0(t), True),
    ("seed W_s (delayed)", None,
     lambda s: mpmath.exp(-0.5 * s) * (1 - mpmath.exp(-0.5 * s)) ** 2 / (0.25 * s ** 3), _seed_f, False),
]


def _timed(fn, repeat=7):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def _rel(got, want):
    return float(np.abs(got - want).max() / np.abs(want).max())


def _ours(case, t, correct=False):
    name, F, _, _, _ = case
    if F is None:
        return lambda: laplace.invert_delayed(SEED_TERMS, t, correct=correct)
    return lambda: laplace.invert(F, t, correct=correct)


def _mpmath(Fmp, t, method, dps=15):
    with mpmath.workdps(dps):
        return np.array([float(mpmath.invertlaplace(Fmp, float(x), method=method)) for x in t])


def _mp_cell(Fmp, f, tm, method, dps=15):
    """(max rel error, time per point) of one mpmath method; nan if it breaks down."""
    t0 = time.perf_counter()
    with np.errstate(all="ignore"):
        try:
            err = _rel(_mpmath(Fmp, tm, method, dps), f(tm))
        except (ZeroDivisionError, ValueError, OverflowError):
            err = float("nan")
    return err, (time.perf_counter() - t0) / tm.size


def _two_sided_seed():
    """W_s(s) / ((s-2)(s+3)) on the line sigma = 1 (strip 0 < Re s < 2) against the convolution
    of the trajectory with the two-sided kernel k = -(1/5)[e^{-3t} H(t) + e^{2t} H(-t)] by
    adaptive quadrature (no mpmath method can do a two-sided inverse)."""
    from scipy.integrate import quad

    def k(x):
        return -(math.exp(-3 * x) if x >= 0 else math.exp(2 * x)) / 5

    def tail(x):                                  # int_{-inf}^x k: the trajectory is 1 after 1.5 s
        return -math.exp(2 * x) / 10 if x <= 0 else -0.1 - (1 - math.exp(-3 * x)) / 15

    def conv(t):
        pts = sorted({0.5, 1.0, 1.5, min(max(t, 0.5), 1.5)})
        return tail(t - 1.5) + sum(quad(lambda u: _seed_f(u) * k(t - u), a, b, epsabs=1e-15,
                                        epsrel=1e-13)[0] for a, b in zip(pts[:-1], pts[1:]) if b > a)

    t = np.linspace(-2.0, 4.0, 601)
    want = np.array([conv(x) for x in t])
    K = lambda s: 1 / ((s - 2) * (s + 3))
    terms = [(tau, (lambda s, G=G: G(s) * K(s))) for tau, G in SEED_TERMS]
    split, dt = _timed(lambda: laplace.invert_delayed(terms, t, method="line", sigma=1.0), repeat=1)
    ws = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s ** 3) * K(s)
    whole, info = laplace.invert_line(ws, t, 1.0, delays=(0.5, 1.0, 1.5), full_output=True)
    print(f"two-sided W_s/((s-2)(s+3)), sigma = 1, t in [-2, 4] ({t.size} points) vs quadrature of "
          f"the convolution: split {_rel(split, want):.1e} ({dt / t.size * 1e6:.0f} us/point), "
          f"whole with delays {_rel(whole, want):.1e} ({info['nodes']} nodes); "
          f"max |f| before 0.5 s: {np.abs(want[t < 0.5]).max():.3e}")


def main() -> int:
    t = np.linspace(0.01, 3.0, N_OURS)
    tm = t[np.linspace(0, N_OURS - 1, N_MP).astype(int)]
    cols = ("flexarm hosono", "flexarm corrected") + MP_METHODS + (f"talbot dps={LOW_DPS}",)
    head = f"{'transform':20s}" + "".join(f" {c:>20s}" for c in cols)
    print(f"max |error| / max |f| and time per point; flexarm on {N_OURS} points, mpmath on {N_MP}"
          " (mpmath at 15 digits unless stated); 'corrected' = invert(..., correct=True)")
    print(head)
    print("-" * len(head))
    ratios, ratios15, misses, seed_ok = [], [], [], True
    for case in CASES:
        name, F, Fmp, f, smooth = case
        plain, corr = [(lambda r: (_rel(r[0], f(t)), r[1] / t.size))(_timed(_ours(case, t, c)))
                       for c in (False, True)]
        errs = {m: _mp_cell(Fmp, f, tm, m) for m in MP_METHODS}
        low = _mp_cell(Fmp, f, tm, "talbot", LOW_DPS)
        cells = [plain, corr, *errs.values(), low]
        print(f"{name:20s}" + "".join(f" {e:8.1e} {tp * 1e6:8.1f}us" for e, tp in cells))
        if smooth:
            # at equal or better accuracy: the faster flexarm variant that is at least as
            # accurate as Talbot at reduced working precision, against that Talbot
            fast = min((c for c in (plain, corr) if c[0] <= low[0]), key=lambda c: c[1], default=corr)
            ratios.append(low[1] / fast[1])
            ratios15.append(errs["talbot"][1] / plain[1])
            if fast[0] > low[0] or low[1] / fast[1] < 1000:
                misses.append(name)
        else:
            seed_ok &= all(not plain[0] >= e for e, _ in errs.values())
    # the same seed trajectory on the line (causal, sigma = 1) and un-split on Hosono's line
    ws = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s ** 3)
    got, dt = _timed(lambda: laplace.invert_delayed(SEED_TERMS, t, method="line", sigma=1.0), repeat=1)
    print(f"{'seed W_s, line':20s} {_rel(got, _seed_f(t)):9.1e} {dt / t.size * 1e6:8.2f} us  "
          "(invert_delayed method='line', sigma=1)")
    got, dt = _timed(lambda: laplace.invert(ws, t))
    print(f"{'seed W_s, unsplit':20s} {_rel(got, _seed_f(t)):9.1e} {dt / t.size * 1e6:8.2f} us  "
          "(Hosono on the whole transform: why invert_delayed splits)")
    _two_sided_seed()
    print(f"time per point, talbot(dps={LOW_DPS}) / the faster flexarm variant at least as accurate "
          "(smooth transforms): "
          f"min {min(ratios):.0f}x, median {np.median(ratios):.0f}x; "
          f"talbot(dps=15) / flexarm plain: min {min(ratios15):.0f}x, median {np.median(ratios15):.0f}x")
    print(f"goal >= 1000x at equal or better accuracy (vs talbot dps={LOW_DPS}): "
          + ("met on all smooth transforms" if not misses else "missed on " + ", ".join(misses))
          + "; at 15 digits Talbot is more accurate (~1e-16) than double-precision Hosono")
    print("goal better than every mpmath method on the delayed seed trajectory: "
          + ("met" if seed_ok else "NOT met"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
