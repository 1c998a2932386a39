"""Benchmark of flexarm.laplace against mpmath.invertlaplace (talbot, dehoog, stehfest).

Same transforms, same error measure (max |error| / max |f| on the points used). flexarm runs on
3000 points in [0.01, 3] s, mpmath (slow, arbitrary precision) on 30 of them; times are per
point, each the best of several runs (flexarm 7, mpmath 3), measured side by side in one run.
Goals: on smooth transforms, equal or better accuracy than Talbot at >= 1000x less time per
point; on the delayed Sasaki tip trajectory, better accuracy than every mpmath method.

"Equal or better accuracy" is made concrete with a ladder of Talbot working precisions
(TALBOT_DPS): per transform, the reference is the most accurate Talbot rung that flexarm's
default (plain Hosono) still matches or beats, and flexarm's time is that of its cheapest
variant (plain or corrected) at least as accurate as that rung. The next, more accurate rung is
reported beside it (against flexarm's corrected variant, where that one is accurate enough), so
the table shows the ratio on both sides of flexarm's accuracy. Talbot's time barely depends on
its precision here (mpmath's per-call overhead dominates), so the two ratios differ mostly by
flexarm's own 2x for the corrected variant.
"""

from __future__ import annotations

import itertools
import math
import time

import mpmath
import numpy as np
from scipy import special

from flexarm import laplace

N_OURS, N_MP = 3000, 30
MP_METHODS = ("talbot", "dehoog", "stehfest")
# Talbot at reduced working precision, where its accuracy comes down to ours (~1e-10): the rungs
# of the "equal accuracy" comparison (at mpmath's default 15 digits it is more accurate)
TALBOT_DPS = (5, 6, 7, 8, 10)
GOAL = 1000.0


def _sasaki_f(t):
    return 2 * (np.maximum(t - 0.5, 0) ** 2 - 2 * np.maximum(t - 1, 0) ** 2 + np.maximum(t - 1.5, 0) ** 2)


SEED_TERMS = [(0.5, lambda s: 4 / s**3), (1.0, lambda s: -8 / s**3), (1.5, lambda s: 4 / s**3)]

# name, numpy F, mpmath F, exact f, smooth?
CASES = [
    ("1/(s+1)", lambda s: 1 / (s + 1), lambda s: 1 / (s + 1), lambda t: np.exp(-t), True),
    (
        "1/((s+.5)^2+4)",
        lambda s: 1 / ((s + 0.5) ** 2 + 4),
        lambda s: 1 / ((s + 0.5) ** 2 + 4),
        lambda t: np.exp(-0.5 * t) * np.sin(2 * t) / 2,
        True,
    ),
    ("1/s^3", lambda s: 1 / s**3, lambda s: 1 / s**3, lambda t: t**2 / 2, True),
    ("s^-1/2", lambda s: 1 / np.sqrt(s), lambda s: 1 / mpmath.sqrt(s), lambda t: 1 / np.sqrt(np.pi * t), True),
    (
        "exp(-sqrt s)",
        lambda s: np.exp(-np.sqrt(s)),
        lambda s: mpmath.exp(-mpmath.sqrt(s)),
        lambda t: np.exp(-1 / (4 * t)) / (2 * np.sqrt(np.pi) * t**1.5),
        True,
    ),
    ("arctan(1/s)", lambda s: np.arctan(1 / s), lambda s: mpmath.atan(1 / s), lambda t: np.sin(t) / t, True),
    (
        "1/sqrt(s^2+1)",
        lambda s: 1 / np.sqrt(s**2 + 1),
        lambda s: 1 / mpmath.sqrt(s**2 + 1),
        lambda t: special.j0(t),
        True,
    ),
    (
        "Sasaki W_s (delayed)",
        None,
        lambda s: mpmath.exp(-0.5 * s) * (1 - mpmath.exp(-0.5 * s)) ** 2 / (0.25 * s**3),
        _sasaki_f,
        False,
    ),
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
    _name, F, _, _, _ = case
    if F is None:
        return lambda: laplace.invert_delayed(SEED_TERMS, t, correct=correct)
    return lambda: laplace.invert(F, t, correct=correct)


def _mpmath(Fmp, t, method, dps=15):
    with mpmath.workdps(dps):
        return np.array([float(mpmath.invertlaplace(Fmp, float(x), method=method)) for x in t])


def _mp_cell(Fmp, f, tm, method, dps=15, repeat=1):
    """(max rel error, time per point) of one mpmath method; nan if it breaks down."""

    def run():
        with np.errstate(all="ignore"):
            try:
                return _rel(_mpmath(Fmp, tm, method, dps), f(tm))
            except (ZeroDivisionError, ValueError, OverflowError):
                return float("nan")

    err, dt = _timed(run, repeat)
    return err, dt / tm.size


def _rungs(ours_plain, variants, ladder):
    """The two Talbot rungs around flexarm's default accuracy, each with the time ratio against
    flexarm's cheapest variant at least as accurate as the rung (None where none is).

    below: the most accurate rung that the default still matches or beats (err >= plain's);
    above: the least accurate rung that is more accurate than the default. Rungs that broke
    down (nan) are skipped. Returns [(dps, err, time, ratio) or None, same for above].
    """
    ok = [(d, e, tp) for d, (e, tp) in ladder.items() if e == e]
    below = min((r for r in ok if r[1] >= ours_plain), key=lambda r: r[1], default=None)
    above = max((r for r in ok if r[1] < ours_plain), key=lambda r: r[1], default=None)

    def ratio(rung):
        if rung is None:
            return None
        fast = [tp for e, tp in variants if e <= rung[1]]
        return (*rung, rung[2] / min(fast) if fast else None)

    return [ratio(below), ratio(above)]


def _rung_text(r) -> str:
    if r is None:
        return f"{'-':>28s}"
    d, e, _tp, q = r
    return f" dps={d:<2d} {e:7.1e} {q:>6.0f}x" if q is not None else f" dps={d:<2d} {e:7.1e}  (none)"


def _two_sided_seed():
    """W_s(s) / ((s-2)(s+3)) on the line sigma = 1 (strip 0 < Re s < 2) against the convolution
    of the trajectory with the two-sided kernel k = -(1/5)[e^{-3t} H(t) + e^{2t} H(-t)] by
    adaptive quadrature (no mpmath method can do a two-sided inverse)."""
    from scipy.integrate import quad

    def k(x):
        return -(math.exp(-3 * x) if x >= 0 else math.exp(2 * x)) / 5

    def tail(x):  # int_{-inf}^x k: the trajectory is 1 after 1.5 s
        return -math.exp(2 * x) / 10 if x <= 0 else -0.1 - (1 - math.exp(-3 * x)) / 15

    def conv(t):
        pts = sorted({0.5, 1.0, 1.5, min(max(t, 0.5), 1.5)})
        return tail(t - 1.5) + sum(
            quad(lambda u: _sasaki_f(u) * k(t - u), a, b, epsabs=1e-15, epsrel=1e-13)[0]
            for a, b in itertools.pairwise(pts)
            if b > a
        )

    t = np.linspace(-2.0, 4.0, 601)
    want = np.array([conv(x) for x in t])

    def K(s):
        return 1 / ((s - 2) * (s + 3))

    terms = [(tau, (lambda s, G=G: G(s) * K(s))) for tau, G in SEED_TERMS]
    split, dt = _timed(lambda: laplace.invert_delayed(terms, t, method="line", sigma=1.0), repeat=1)

    def ws(s):
        return np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s**3) * K(s)

    whole, info = laplace.invert_line(ws, t, 1.0, delays=(0.5, 1.0, 1.5), full_output=True)
    print(
        f"two-sided W_s/((s-2)(s+3)), sigma = 1, t in [-2, 4] ({t.size} points) vs quadrature of "
        f"the convolution: split {_rel(split, want):.1e} ({dt / t.size * 1e6:.0f} us/point), "
        f"whole with delays {_rel(whole, want):.1e} ({info['nodes']} nodes); "
        f"max |f| before 0.5 s: {np.abs(want[t < 0.5]).max():.3e}"
    )


def main() -> int:
    t = np.linspace(0.01, 3.0, N_OURS)
    tm = t[np.linspace(0, N_OURS - 1, N_MP).astype(int)]
    cols = ("flexarm hosono", "flexarm corrected") + MP_METHODS
    head = f"{'transform':20s}" + "".join(f" {c:>20s}" for c in cols)
    print(
        f"max |error| / max |f| and time per point; flexarm on {N_OURS} points, mpmath on {N_MP}"
        " at 15 digits; 'corrected' = invert(..., correct=True)"
    )
    print(head)
    print("-" * len(head))
    smooth_rows, seed_ok = [], True
    for case in CASES:
        name, _F, Fmp, f, smooth = case
        plain, corr = [(lambda r: (_rel(r[0], f(t)), r[1] / t.size))(_timed(_ours(case, t, c))) for c in (False, True)]
        errs = {m: _mp_cell(Fmp, f, tm, m) for m in MP_METHODS}
        cells = [plain, corr, *errs.values()]
        print(f"{name:20s}" + "".join(f" {e:8.1e} {tp * 1e6:8.1f}us" for e, tp in cells))
        if smooth:
            ladder = {d: _mp_cell(Fmp, f, tm, "talbot", d, repeat=3) for d in TALBOT_DPS}
            smooth_rows.append((name, plain, ladder, _rungs(plain[0], (plain, corr), ladder)))
        else:
            seed_ok &= all(not plain[0] >= e for e, _ in errs.values())
    print()
    print(
        "Talbot at reduced working precision (error, time per point) and the time ratio "
        "Talbot / flexarm at equal or better flexarm accuracy:"
    )
    print(
        f"{'transform':20s}"
        + "".join(f" {'talbot dps=' + str(d):>18s}" for d in TALBOT_DPS)
        + f" {'rung flexarm matches':>28s} {'next, more accurate rung':>28s}"
    )
    misses, at_rung, next_rung = [], [], []
    for name, _plain, ladder, (below, above) in smooth_rows:
        print(
            f"{name:20s}"
            + "".join(f" {e:7.1e} {tp * 1e6:7.0f}us" for e, tp in ladder.values())
            + _rung_text(below)
            + _rung_text(above)
        )
        # no rung at or below the default: Talbot is more accurate than the default even at its
        # lowest precision; the next rung's ratio (corrected flexarm) is then the comparison
        ref = below if below is not None else above
        if ref is None or ref[3] is None or ref[3] < GOAL:
            misses.append(name)
        else:
            at_rung.append(ref[3])
        if above is not None and above[3] is not None:
            next_rung.append(above[3])

    # the same Sasaki trajectory on the line (causal, sigma = 1) and un-split on Hosono's line
    def ws(s):
        return np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s**3)

    got, dt = _timed(lambda: laplace.invert_delayed(SEED_TERMS, t, method="line", sigma=1.0), repeat=1)
    print(
        f"{'Sasaki W_s, line':20s} {_rel(got, _sasaki_f(t)):9.1e} {dt / t.size * 1e6:8.2f} us  "
        "(invert_delayed method='line', sigma=1)"
    )
    got, dt = _timed(lambda: laplace.invert(ws, t))
    print(
        f"{'Sasaki W_s, unsplit':20s} {_rel(got, _sasaki_f(t)):9.1e} {dt / t.size * 1e6:8.2f} us  "
        "(Hosono on the whole transform: why invert_delayed splits)"
    )
    _two_sided_seed()
    if at_rung:
        print(
            f"ratio at the most accurate Talbot rung that flexarm's default matches: "
            f"min {min(at_rung):.0f}x, median {np.median(at_rung):.0f}x"
        )
    if next_rung:
        print(
            f"ratio at the next, more accurate rung (flexarm corrected): "
            f"min {min(next_rung):.0f}x, median {np.median(next_rung):.0f}x"
        )
    print(
        f"goal >= {GOAL:.0f}x at equal or better accuracy: "
        + ("met on all smooth transforms" if not misses else "missed on " + ", ".join(misses))
        + "; at 15 digits Talbot is more accurate (~1e-16) than double-precision Hosono"
    )
    print(
        "goal better than every mpmath method on the delayed Sasaki tip trajectory: "
        + ("met" if seed_ok else "NOT met")
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
