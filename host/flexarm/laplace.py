"""Numerical inverse Laplace transforms.

Two methods, for two kinds of transform:

* **Hosono** (`invert`, default; Sasaki & Inooka eq. 20-28). For a *causal* f(t), t > 0, whose
  transform F(s) is analytic right of some abscissa. exp(s) in the Bromwich integral is replaced
  by E_ec(s, a) = e^a / (2 cosh(a - s)); its poles turn the integral into the series
  f_ec(t, a) = (e^a/t) sum F_n, F_n = (-1)^n Im F((a + j(n - 1/2)pi)/t), which is summed with the
  (l, m) Euler transformation. The nodes lie on the line Re s = a/t, so the result is the causal
  inverse only when a/t lies right of every singularity of F. Fast (l + m evaluations of F per
  time) and accurate for smooth transforms. Transforms with delay factors e^{-tau s} make the
  series oscillate and the Euler sum converge slowly: split them with `invert_delayed`.

  Choice of a: eq. 22 says f_ec = f(t) - e^{-2a} f(3t) + ..., so the bias is e^{-2a} f(3t)
  (`hosono_error_estimate`), while the terms of the series are of size e^a |F| / t and cancel
  to f, so round-off grows like e^a * eps. The default a = 13 puts the bias at 5e-12 f(3t) and
  the round-off near 1e-10 of the largest term; with (l, m) = (16, 16), 32 evaluations of F per
  time, the Euler sum's truncation is below that for smooth transforms (measured: <= 5e-10 of
  max|f| on the test pairs, t in [0.01, 3]; (12, 16) gives 6e-9, a = 12.5 gives 1e-9).
  `invert(..., correct=True)` adds e^{-2a} f_ec(3t) (eq. 22 again), which cancels the leading
  bias, so that a = 9 suffices: about 4e-12 of max|f|, for 64 instead of 32 evaluations.

* **Bromwich line** (`invert_line`, or `method="line"`). For transforms analytic only in a strip
  alpha1 < Re s < alpha2, e.g. the bounded (non-causal) inverse of a non-minimum-phase system
  whose transform has right-half-plane poles. The integral on the fixed line Re s = sigma in the
  strip gives the two-sided inverse, valid for every real t (t <= 0 holds the anticausal part).
  The line is sampled uniformly (trapezoid rule, step h, aliasing period 2 pi/h) and the slowly
  decaying high-frequency part (1/s^k, also behind known delays e^{-tau s}) is fitted and
  subtracted with an exactly invertible asymptote; h and the cut-off are refined until two
  refinements agree to `tol`. Limits: round-off is about e^{sigma t} eps (1/2pi) int |F| dw, so
  keep |sigma| max|t| to about 10; tails that are not powers of s (ln s / s) converge only
  slowly (plain truncation); a transform that grows along the line (the damped beam's exact
  inverse, like e^{c |w|^{1/4}}) needs a band-limiting window before it is passed in.

`invert_delayed` inverts F(s) = sum_j e^{-tau_j s} G_j(s) piece by piece with either method
(Hosono: causal pieces, H(t - tau_j) g_j(t - tau_j); line: two-sided pieces on the same line,
including times before each delay, where a piece's anticausal part lives).

Conventions: t in seconds, s in 1/s (any consistent units work); F maps a complex numpy array
to a complex array of the same shape and satisfies F(conj s) = conj F(s) (f real). Where f jumps
(at t = 0 for the line method, at a delay tau_j), the value returned exactly at the jump is set
by `at_delay`: "mid" (default, (f(t-) + f(t+))/2, what the Bromwich integral converges to),
"right" or "left".
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg
from scipy.special import comb

__all__ = [
    "DEFAULT_A",
    "DEFAULT_L",
    "DEFAULT_M",
    "CORRECTED_A",
    "CORRECTED_L",
    "CORRECTED_M",
    "euler_coefficients",
    "euler_weights",
    "hosono_nodes",
    "hosono_terms",
    "euler_sum",
    "hosono_approximation",
    "hosono_corrected",
    "invert",
    "hosono_error_estimate",
    "invert_delayed",
    "invert_line",
]

#: Default Hosono parameters (see the module docstring for the trade-off of a).
DEFAULT_A = 13.0
DEFAULT_L = 16
DEFAULT_M = 16
#: Defaults with the eq. 22 bias correction (`invert(..., correct=True)`).
CORRECTED_A = 9.0
CORRECTED_L = 14
CORRECTED_M = 18

_AT_DELAY = {"left": 0.0, "mid": 0.5, "right": 1.0}


# ----------------------------------------------------------------------------------- validation


def _check_callable(F) -> Callable:
    if not callable(F):
        raise TypeError(f"F must be a callable mapping complex s to F(s), got {type(F).__name__}")
    return F


def _as_times(t, *, positive: bool) -> np.ndarray:
    """Times as a float array (any shape); Hosono needs t > 0."""
    arr = np.asarray(t, dtype=float)
    if arr.size == 0:
        raise ValueError("t is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError("t must be finite")
    if positive and np.any(arr <= 0.0):
        raise ValueError(
            "Hosono's method inverts causal transforms for t > 0 only "
            f"(got min t = {arr.min():g}); "
            "use method='line' with a sigma in the strip of analyticity for t <= 0"
        )
    return arr


def _check_hosono_params(a, l, m) -> tuple[float, int, int]:
    if isinstance(a, bool) or not isinstance(a, numbers.Real):
        raise TypeError(f"a must be a real number, got {type(a).__name__}")
    a = float(a)
    if not (math.isfinite(a) and 0.0 < a <= 40.0):
        raise ValueError(f"a must satisfy 0 < a <= 40 (round-off grows like e^a), got {a!r}")
    for name, v, lo in (("l", l, 1), ("m", m, 0)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise TypeError(f"{name} must be an integer, got {type(v).__name__}")
        if int(v) < lo or int(v) > 2000:
            raise ValueError(f"{name} must be in [{lo}, 2000], got {v}")
    return float(a), int(l), int(m)


def _check_at_delay(at_delay: str) -> float:
    try:
        return _AT_DELAY[at_delay]
    except (KeyError, TypeError):
        raise ValueError(f"at_delay must be one of {sorted(_AT_DELAY)}, got {at_delay!r}") from None


def _evaluate(F: Callable, s: np.ndarray, *, check: bool = True) -> np.ndarray:
    """F on the array s, checked: same shape (scalars broadcast), finite (unless check=False,
    for callers that check their reduced result with `_check_finite`)."""
    val = np.asarray(F(s))
    if val.shape != s.shape:
        try:
            val = np.broadcast_to(val, s.shape)
        except ValueError:
            raise ValueError(f"F returned shape {val.shape} for nodes of shape {s.shape}") from None
    val = val.astype(complex, copy=False)
    if check:
        _check_finite(val, val, s)
    return val


def _check_finite(result: np.ndarray, val: np.ndarray, s: np.ndarray) -> None:
    """Raise if `result` (val itself or a sum over it) is not finite, naming the bad nodes."""
    if not np.all(np.isfinite(result)):
        bad = ~np.isfinite(val)
        where = f", first at s = {s[bad].flat[0]:.6g}" if bad.any() else ""
        raise ValueError(
            f"F is not finite at {int(bad.sum())} node(s){where} (overflow? use a bounded formulation of F)"
        )


# --------------------------------------------------------------------------- Hosono, eq. 20-28


def euler_coefficients(m: int) -> np.ndarray:
    """A_m0 .. A_mm of eq. 27: A_mm = 1, A_m,n-1 = A_mn + C(m+1, n).

    Equivalently A_mn = sum_{k=n+1}^{m+1} C(m+1, k), the upper partial sums of the binomial
    coefficients; with them eq. 26, sum_{n<=m} D^n F_k / 2^{n+1} = 2^{-m-1} sum_n A_mn F_{k+n},
    holds with D^n F_k = sum_i C(n, i) F_{k+i} (Euler's transformation of an alternating series).
    """
    _check_hosono_params(1.0, 1, m)
    binom = comb(m + 1, np.arange(m + 2), exact=False)
    return np.cumsum(binom[::-1])[::-1][1:]


def euler_weights(l: int, m: int) -> np.ndarray:
    """Weights w_1..w_{l+m} with eq. 28's bracket = sum_n w_n F_n (ones, then A_mn / 2^{m+1})."""
    _check_hosono_params(1.0, l, m)
    return np.concatenate([np.ones(l - 1), euler_coefficients(m) * 2.0 ** (-m - 1)])


def hosono_nodes(t: np.ndarray, a: float, count: int) -> np.ndarray:
    """Nodes s_n = (a + j(n - 1/2) pi) / t for n = 1..count, shape t.shape + (count,) (eq. 24)."""
    n = np.arange(1, count + 1)
    return (a + 1j * (n - 0.5) * np.pi) * (1.0 / np.asarray(t, dtype=float))[..., None]


def _alternating_sign(count: int) -> np.ndarray:
    return np.where(np.arange(1, count + 1) % 2 == 0, 1.0, -1.0)


def hosono_terms(F: Callable, t: np.ndarray, a: float, count: int) -> np.ndarray:
    """F_n = (-1)^n Im F(s_n) of eq. 24, n = 1..count; F is called once on all (t, n) nodes."""
    return _alternating_sign(count) * _evaluate(F, hosono_nodes(t, a, count)).imag


def euler_sum(terms: np.ndarray, l: int, m: int) -> np.ndarray:
    """Bracket of eq. 28: sum_{n<l} F_n + 2^{-m-1} sum_{n<=m} A_mn F_{l+n}, over the last axis."""
    return terms[..., : l + m] @ euler_weights(l, m)


#: Nodes per call of F in `hosono_approximation` when the caller does not say: blocks of about
#: 16k complex values (256 KiB) stay in the CPU cache through F's chain of numpy operations,
#: which makes typical F 1.2-2x faster than one call on all 3000 x 32 nodes (`make bench`).
NODES_PER_CALL = 16384


def hosono_approximation(
    F: Callable, t: np.ndarray, a: float, l: int, m: int, *, times_per_call: int | None = None
) -> np.ndarray:
    """f_ec^{lm}(t, a) of eq. 28 for t > 0.

    Same as e^a/t * euler_sum(hosono_terms(...)), with the signs (-1)^n of eq. 24 folded into
    the Euler weights and the finiteness check done on the result (2x faster). F is called on
    blocks of `times_per_call` times (all l + m nodes of each; default: NODES_PER_CALL nodes
    per block), in the order of t.ravel(); a caller that serves several transforms from one
    evaluation of the same nodes (beam's memo) passes t.size to get a single call.
    """
    t = np.asarray(t, dtype=float)
    count = l + m
    flat = t.ravel()
    block = max(1, NODES_PER_CALL // count) if times_per_call is None else int(times_per_call)
    if block < 1:
        raise ValueError(f"times_per_call must be >= 1, got {times_per_call}")
    weights = _alternating_sign(count) * euler_weights(l, m)
    out = np.empty(flat.size)
    for i in range(0, flat.size, block):
        s = hosono_nodes(flat[i : i + block], a, count)
        val = _evaluate(F, s, check=False)
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite F is reported below
            out[i : i + block] = val.imag @ weights
        _check_finite(out[i : i + block], val, s)
    return (np.exp(a) / flat * out).reshape(t.shape)


def hosono_corrected(
    F: Callable, t: np.ndarray, a: float, l: int, m: int, *, times_per_call: int | None = None
) -> np.ndarray:
    """f_ec(t, a) + e^{-2a} f_ec(3t, a): eq. 22 used to cancel its own leading bias.

    What is left is e^{-4a} (f(9t) - f(5t)) + ..., so a much smaller a (less round-off, which
    grows like e^a) reaches the same bias: a = 9 with (l, m) = (14, 18) gives 4e-12 of max|f| on
    the test pairs (vs 4e-10 for the plain default), for twice the evaluations of F (on the
    times t, then 3t, blocked as in `hosono_approximation`).
    """
    t = np.asarray(t, dtype=float)
    both = hosono_approximation(F, np.stack([t, 3.0 * t]), a, l, m, times_per_call=times_per_call)
    return both[0] + np.exp(-2.0 * a) * both[1]


def invert(
    F: Callable,
    t,
    *,
    a: float | None = None,
    l: int | None = None,
    m: int | None = None,
    method: str = "hosono",
    correct: bool = False,
    sigma: float | None = None,
    times_per_call: int | None = None,
    **line_options,
) -> np.ndarray:
    """Inverse Laplace transform f(t) of F(s).

    method="hosono" (default): causal f at t > 0 by eq. 28 with parameters (a, l, m), by default
    (DEFAULT_A, DEFAULT_L, DEFAULT_M) = (13, 16, 16). correct=True: `hosono_corrected`, with
    defaults (CORRECTED_A, CORRECTED_L, CORRECTED_M) = (9, 14, 18), about 100x more accurate
    for twice the work. times_per_call: see `hosono_approximation`.
    method="line": two-sided inverse on the line Re s = sigma (see `invert_line`, which takes
    the extra keyword options).
    """
    F = _check_callable(F)
    if method == "hosono":
        if sigma is not None or line_options:
            raise TypeError("sigma and line options apply to method='line' only")
        if times_per_call is not None and (
            isinstance(times_per_call, bool) or not isinstance(times_per_call, numbers.Integral)
        ):
            raise TypeError(f"times_per_call must be an integer, got {type(times_per_call).__name__}")
        da, dl, dm = (CORRECTED_A, CORRECTED_L, CORRECTED_M) if correct else (DEFAULT_A, DEFAULT_L, DEFAULT_M)
        a, l, m = _check_hosono_params(da if a is None else a, dl if l is None else l, dm if m is None else m)
        t = _as_times(t, positive=True)
        solve = hosono_corrected if correct else hosono_approximation
        return solve(F, t, a, l, m, times_per_call=times_per_call)
    if times_per_call is not None:
        raise TypeError("times_per_call applies to method='hosono' only")
    if method == "line":
        if sigma is None:
            raise ValueError("method='line' needs sigma, the abscissa of the Bromwich line")
        return invert_line(F, t, sigma, **line_options)
    raise ValueError(f"method must be 'hosono' or 'line', got {method!r}")


def hosono_error_estimate(F, t, *, a: float = DEFAULT_A, l: int = DEFAULT_L, m: int = DEFAULT_M) -> np.ndarray:
    """Bias of Hosono's approximation that eq. 22 predicts: f_ec(t) - f(t) ~ -e^{-2a} f(3t).

    f(3t) is itself computed by Hosono's method. F may also be a list of (tau_j, G_j) pieces
    as for `invert_delayed`; then each piece contributes -e^{-2a} g_j(3(t - tau_j)).
    Returned per t, signed.
    """
    a, l, m = _check_hosono_params(a, l, m)
    t = _as_times(t, positive=True)
    if callable(F):
        return -np.exp(-2.0 * a) * invert(F, 3.0 * t, a=a, l=l, m=m)
    total = np.zeros_like(t)
    for tau, G in _check_terms(F):  # each piece's bias is -e^{-2a} g_j(3 (t - tau_j))
        shifted = t - tau
        pos = shifted > 0.0
        if pos.any():
            total[pos] -= np.exp(-2.0 * a) * invert(G, 3.0 * shifted[pos], a=a, l=l, m=m)
    return total


# --------------------------------------------------------------------------------- delays


def _check_terms(terms) -> list[tuple[float, Callable]]:
    if callable(terms) or not isinstance(terms, Sequence) or len(terms) == 0:
        raise TypeError("terms must be a non-empty list of (tau, G) pairs")
    out = []
    for k, term in enumerate(terms):
        try:
            tau, G = term
        except (TypeError, ValueError):
            raise TypeError(f"terms[{k}] must be a (tau, G) pair") from None
        if isinstance(tau, bool) or not isinstance(tau, numbers.Real) or not math.isfinite(tau):
            raise ValueError(f"terms[{k}]: delay tau must be a finite real number, got {tau!r}")
        out.append((float(tau), _check_callable(G)))
    return out


def _hosono_piece(G: Callable, shifted: np.ndarray, jump: float, opts: dict) -> np.ndarray:
    """H(t') g(t') for one causal piece; at t' == 0 `jump` times g(0+)."""
    out = np.zeros_like(shifted)
    pos = shifted > 0.0
    if pos.any():
        out[pos] = invert(G, shifted[pos], **opts)
    zero = shifted == 0.0
    if zero.any() and jump:
        # g(0+) by the inversion at a tiny time (relative to the largest time asked for)
        eps = 1e-9 * max(1.0, float(np.abs(shifted).max()))
        out[zero] = jump * invert(G, np.array([eps]), **opts)[0]
    return out


def invert_delayed(terms, t, *, method: str = "hosono", at_delay: str = "mid", **options) -> np.ndarray:
    """Inverse of F(s) = sum_j e^{-tau_j s} G_j(s), terms = [(tau_j, G_j), ...].

    Returns sum_j g_j(t - tau_j), each G_j inverted without its delay:
    method="hosono": causal pieces H(t - tau_j) g_j(t - tau_j), t > 0 not required (pieces vanish
    before their delay); exactly at t = tau_j a piece takes `at_delay` of its jump g_j(0+)
    ("mid": g_j(0+)/2, the Bromwich value; "right": g_j(0+); "left": 0).
    method="line": two-sided pieces on the line Re s = sigma (pass sigma=..., and optionally the
    `invert_line` options), evaluated at every t - tau_j, also before the delay.
    """
    pieces = _check_terms(terms)
    t = _as_times(t, positive=False)
    jump = _check_at_delay(at_delay)
    total = np.zeros_like(t)
    if method == "hosono":
        if "sigma" in options:
            raise TypeError("sigma applies to method='line' only")
        for tau, G in pieces:
            total += _hosono_piece(G, t - tau, jump, options)
        return total
    if method == "line":
        if options.get("sigma") is None:
            raise ValueError("method='line' needs sigma, the abscissa of the Bromwich line")
        sigma = options.pop("sigma")
        if "delays" in options:
            raise TypeError("invert_delayed sets the delays itself")
        for tau, G in pieces:
            total += invert_line(G, t - tau, sigma, at_delay=at_delay, **options)
        return total
    raise ValueError(f"method must be 'hosono' or 'line', got {method!r}")


# --------------------------------------------------------------------------- Bromwich line


def _line_sum(values: np.ndarray, step: float, t: np.ndarray, sigma: float) -> np.ndarray:
    """Trapezoid rule of (1/2pi) int F(sigma + i w) e^{(sigma + i w) t} dw on nodes w_k = k step.

    values[k] = F(sigma + i k step), k = 0..N; F(conj s) = conj F(s) folds w < 0 onto w > 0.
    The sum sum_k v_k e^{i k step t} is split as k = j b + r, so that it is one matrix product
    (t x b) @ (b x blocks) plus one phase per block: O(len(t) * N) multiply-adds in BLAS.
    """
    v = values.astype(complex, copy=True)
    v[0] *= 0.5
    n = v.size
    b = max(1, int(math.isqrt(n)))
    blocks = -(-n // b)
    v = np.concatenate([v, np.zeros(blocks * b - n, complex)]).reshape(blocks, b)
    flat = t.ravel()
    out = np.empty(flat.size)
    chunk = 2048
    r = np.arange(b)
    j = np.arange(blocks) * b
    for i in range(0, flat.size, chunk):
        theta = step * flat[i : i + chunk, None]
        inner = np.exp(1j * theta * r) @ v.T  # (chunk, blocks)
        total = np.einsum("ij,ij->i", np.exp(1j * theta * j), inner)
        out[i : i + chunk] = total.real
    return (step / np.pi * np.exp(sigma * flat) * out).reshape(t.shape)


def _line_bound(values, step, t, sigma) -> float:
    """max over t of e^{sigma t} (1/2pi) int |F| dw (trapezoid): a bound of |f| on the samples."""
    weight = step / np.pi * (np.abs(values).sum() - 0.5 * abs(values[0]))
    return float(weight * np.exp(sigma * t).max())


def _asymptote_exponents(order: int, powers: str) -> np.ndarray:
    """Exponents e of the asymptote terms (s - p)^{-e}: 1..order, or 1/2, 1, ..., order."""
    step = 1.0 if powers == "integer" else 0.5
    return np.arange(1, round(order / step) + 1) * step


def _asymptote_basis(s, sigma, p, delays, expo, scale):
    """Columns e^{-tau (s - sigma)} (scale / (s - p))^e for every exponent e and delay tau."""
    z = scale / (s - p)  # principal powers: cut along (-inf, p), left of the line
    powers = z[:, None] ** expo
    cols = [np.exp(-tau * (s - sigma))[:, None] * powers for tau in delays]
    return np.concatenate(cols, axis=1)


def _asymptote_inverse(t, coef, sigma, p, delays, expo, scale, jump):
    """Exact inverse of the fitted asymptote: (t - tau)^{e-1} e^{p (t - tau)} / Gamma(e) H(t - tau).

    At t = tau exactly: `jump` times the e = 1 coefficient (the jump), infinite if an e < 1
    term is present (f itself is infinite there; a fitted e < 1 coefficient below 1e-6 of the
    largest one, in the band-normalised basis, counts as absent).
    """
    out = np.zeros_like(t)
    gamma = np.array([math.gamma(e) for e in expo])
    n = expo.size
    for i, tau in enumerate(delays):
        c = coef[i * n : (i + 1) * n] * scale**expo * math.exp(sigma * tau)
        x = t - tau
        pos = x > 0.0
        xp = x[pos]
        out[pos] += ((xp[:, None] ** (expo - 1) / gamma) @ c) * np.exp(p * xp)
        at = x == 0.0
        if at.any():
            raw = coef[i * n : (i + 1) * n]
            singular = (expo < 1) & (np.abs(raw) > 1e-6 * np.abs(raw).max())
            out[at] += jump * c[expo == 1].sum() + (np.inf * np.sign(c[singular].sum()) if singular.any() else 0.0)
    return out


def _line_estimate(omega, values, t, sigma, delays, expo, jump):
    """Line inversion from samples on [0, W]: fit the asymptote on [W/4, W], subtract, sum.

    The fit uses the basis e^{-tau s} (s - p)^{-e} with p = sigma - mu, whose inverse
    (t - tau)^{e-1} e^{p (t - tau)} / Gamma(e) is exact. mu = W/64 keeps the basis close to pure
    powers of 1/s in the band (so the fitted low orders, which also act beyond W, are accurate),
    and mu >= 40/period makes the asymptote's inverse die out within one aliasing period. The
    fit is kept only when it explains the band well, also in its top tenth (a transform that
    decays faster than any power, like e^{-sqrt(s)}, is not fitted); otherwise the plain
    truncated sum is used.
    """
    step = omega[1] - omega[0]
    W = omega[-1]
    s = sigma + 1j * omega
    band = omega >= W / 4
    nbasis = expo.size * len(delays)
    if nbasis and band.sum() >= 4 * nbasis:
        p = sigma - max(W / 64.0, 40.0 * step / (2.0 * np.pi))
        stride = max(1, int(band.sum() // (24 * nbasis)))
        sb = s[band][::stride]
        A = _asymptote_basis(sb, sigma, p, delays, expo, W)
        y = values[band][::stride]
        coef = scipy.linalg.lstsq(
            np.vstack([A.real, A.imag]), np.concatenate([y.real, y.imag]), lapack_driver="gelsy", check_finite=False
        )[0]
        miss = np.abs(A @ coef - y)
        top = omega[band][::stride] >= 0.9 * W  # must hold up to W, where it takes over
        resid = max(
            float(np.linalg.norm(miss)) / max(float(np.linalg.norm(y)), 1e-300),
            float(miss[top].max()) / max(float(np.abs(y[top]).max()), 1e-300),
        )
        if resid < 1e-2:
            rem = values - _asymptote_basis(s, sigma, p, delays, expo, W) @ coef
            return _line_sum(rem, step, t, sigma) + _asymptote_inverse(t, coef, sigma, p, delays, expo, W, jump)
    return _line_sum(values, step, t, sigma)


def invert_line(
    F: Callable,
    t,
    sigma: float,
    *,
    delays: Sequence[float] = (0.0,),
    strip: tuple[float, float] | None = None,
    tol: float = 1e-10,
    order: int = 8,
    powers: str = "integer",
    max_nodes: int = 2**20,
    at_delay: str = "mid",
    full_output: bool = False,
):
    """Two-sided inverse f(t) = (1/2pi) int F(sigma + i w) e^{(sigma + i w) t} dw, any real t.

    sigma: abscissa of the line, inside the strip where F is analytic (this chooses which
    inverse: left of all singularities gives the anticausal one, right of all the causal one).
    delays: the tau_j of the e^{-tau_j s} factors in F's high-frequency behaviour (0 for none);
    the asymptote sum_j e^{-tau_j s} sum_k c_jk / (s - p)^k, k = 1..order, is fitted and inverted
    exactly. powers="half" fits k = 1/2, 1, 3/2, ..., order instead (transforms that go like
    s^{-1/2}, e.g. diffusion or undamped-beam factors); order=0 switches the fit off.
    strip: (alpha1, alpha2), optional; checks sigma and sets the first aliasing period from the
    decay rate min(sigma - alpha1, alpha2 - sigma).
    tol: relative target for both the aliasing and the truncation estimate, relative to
    max(max |f| over t, 1e-3 e^{sigma t} (1/2pi) int |F| dw), so that times where f vanishes
    do not demand the impossible; a RuntimeWarning is issued if it is not met within max_nodes
    samples of F. The first aliasing period is 4 x the span of t, 0 and the delays (at least
    4 s), or longer from the strip.
    full_output: also return a dict with the step h, cut-off W, node count, error estimates.
    """
    F = _check_callable(F)
    t = _as_times(t, positive=False)
    if isinstance(sigma, bool) or not isinstance(sigma, numbers.Real) or not math.isfinite(sigma):
        raise ValueError(f"sigma must be a finite real number, got {sigma!r}")
    sigma = float(sigma)
    delays = tuple(float(d) for d in delays)
    if not delays or not all(math.isfinite(d) for d in delays):
        raise ValueError("delays must be a non-empty sequence of finite numbers")
    if not (isinstance(order, numbers.Integral) and 0 <= order <= 12):
        raise ValueError(f"order must be an integer in [0, 12], got {order!r}")
    if powers not in ("integer", "half"):
        raise ValueError(f"powers must be 'integer' or 'half', got {powers!r}")
    expo = _asymptote_exponents(int(order), powers)
    if not (0.0 < tol < 1.0):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    jump = _check_at_delay(at_delay)

    lo = min(float(t.min()), 0.0, *delays)
    hi = max(float(t.max()), 0.0, *delays)
    span = max(hi - lo, 1.0)  # unknown time scale: start from 1 s, refine below
    period = 4.0 * span
    if strip is not None:
        a1, a2 = (float(x) for x in strip)
        if not a1 < sigma < a2:
            raise ValueError(f"sigma = {sigma:g} is not inside the strip ({a1:g}, {a2:g})")
        period = max(period, span + 25.0 / min(sigma - a1, a2 - sigma))

    # samples on the finest grid k * hf, k = 0..kmax; coarse = every other node
    hf = 2.0 * np.pi / period / 2.0
    kmax = 2048
    omega = hf * np.arange(kmax + 1)
    values = _evaluate(F, sigma + 1j * omega)
    info = {}
    while True:
        W = omega[-1]
        half = kmax // 2
        fine = _line_estimate(omega, values, t, sigma, delays, expo, jump)
        coarse_h = _line_estimate(omega[::2], values[::2], t, sigma, delays, expo, jump)
        short_w = _line_estimate(omega[: half + 1], values[: half + 1], t, sigma, delays, expo, jump)
        ok = np.isfinite(fine)  # f itself may be infinite at a delay
        if not ok.any():
            break
        scale = max(float(np.abs(fine[ok]).max()), 1e-3 * _line_bound(values, hf, t, sigma), 1e-300)
        err_alias = float(np.abs(fine[ok] - coarse_h[ok]).max()) / scale
        err_trunc = float(np.abs(fine[ok] - short_w[ok]).max()) / scale
        info = {
            "sigma": sigma,
            "h": hf,
            "W": W,
            "nodes": kmax + 1,
            "period": 2 * np.pi / hf,
            "alias_estimate": err_alias,
            "truncation_estimate": err_trunc,
        }
        if err_alias <= tol and err_trunc <= tol:
            break
        grow = (2 if err_alias > tol else 1) * (2 if err_trunc > tol else 1)
        if (kmax + 1) * grow > max_nodes:
            warnings.warn(
                f"invert_line: tolerance {tol:g} not reached with {kmax + 1} nodes "
                f"(aliasing ~{err_alias:.1e}, truncation ~{err_trunc:.1e} relative)",
                RuntimeWarning,
                stacklevel=2,
            )
            break
        if err_alias > tol:  # halve h: evaluate the new odd nodes
            hf /= 2.0
            kmax *= 2
            new = _evaluate(F, sigma + 1j * hf * np.arange(1, kmax + 1, 2))
            merged = np.empty(kmax + 1, complex)
            merged[0::2], merged[1::2] = values, new
            values = merged
        if err_trunc > tol:  # double W: evaluate the new top nodes
            ks = np.arange(kmax + 1, 2 * kmax + 1)
            values = np.concatenate([values, _evaluate(F, sigma + 1j * hf * ks)])
            kmax *= 2
        omega = hf * np.arange(kmax + 1)
    return (fine, info) if full_output else fine
