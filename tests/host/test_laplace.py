"""Tests of flexarm.laplace against analytic transform pairs and independent references."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special
from scipy.integrate import quad

from flexarm import laplace as L

T = np.linspace(0.01, 3.0, 3000)          # the accuracy grid of the task
TOL = 1e-8                                # max abs error / max |f|, default options


def H(x):
    return (x > 0).astype(float)


# (name, F(s), f(t)) for causal f, t > 0
PAIRS = [
    ("1/(s+1)", lambda s: 1 / (s + 1), lambda t: np.exp(-t)),
    ("1/((s+1)(s+2))", lambda s: 1 / ((s + 1) * (s + 2)), lambda t: np.exp(-t) - np.exp(-2 * t)),
    ("1/((s+1/2)^2+4)", lambda s: 1 / ((s + 0.5) ** 2 + 4), lambda t: np.exp(-0.5 * t) * np.sin(2 * t) / 2),
    ("s/(s^2+9)", lambda s: s / (s ** 2 + 9), lambda t: np.cos(3 * t)),
    ("5/(s(s^2+2s+5))", lambda s: 5 / (s * (s ** 2 + 2 * s + 5)),
     lambda t: 1 - np.exp(-t) * (np.cos(2 * t) + 0.5 * np.sin(2 * t))),
    ("s^-1/2", lambda s: 1 / np.sqrt(s), lambda t: 1 / np.sqrt(np.pi * t)),
    ("exp(-sqrt(s))", lambda s: np.exp(-np.sqrt(s)),
     lambda t: np.exp(-1 / (4 * t)) / (2 * np.sqrt(np.pi) * t ** 1.5)),
    ("ln(s)/s", lambda s: np.log(s) / s, lambda t: -np.euler_gamma - np.log(t)),
    ("arctan(1/s)", lambda s: np.arctan(1 / s), lambda t: np.sin(t) / t),
    ("1/s", lambda s: 1 / s, lambda t: np.ones_like(t)),
    ("1/s^2", lambda s: 1 / s ** 2, lambda t: t),
    ("1/s^3", lambda s: 1 / s ** 3, lambda t: t ** 2 / 2),
    ("1/s^5", lambda s: 1 / s ** 5, lambda t: t ** 4 / 24),
    ("1/sqrt(s^2+1)", lambda s: 1 / np.sqrt(s ** 2 + 1), lambda t: special.j0(t)),
    ("exp(-1/s)/sqrt(s)", lambda s: np.exp(-1 / s) / np.sqrt(s),
     lambda t: np.cos(2 * np.sqrt(t)) / np.sqrt(np.pi * t)),
]


def sasaki_trajectory(t):
    """Inverse of W_s(s) = e^{-0.5s}(1 - e^{-0.5s})^2 / (0.25 s^3): 2 sum_j c_j (t - tau_j)_+^2."""
    return 2 * (np.maximum(t - 0.5, 0) ** 2 - 2 * np.maximum(t - 1, 0) ** 2 + np.maximum(t - 1.5, 0) ** 2)


def sasaki_terms(G=lambda s: 1.0):
    """W_s(s) G(s) expanded: (1 - 2e^{-0.5s} + e^{-s}) e^{-0.5s} * 4/s^3 * G(s)."""
    return [(tau, (lambda s, c=c: c * 4 / s ** 3 * G(s))) for tau, c in ((0.5, 1.0), (1.0, -2.0), (1.5, 1.0))]


DELAYED = [
    ("e^{-s}/s", [(1.0, lambda s: 1 / s)], lambda t: H(t - 1)),
    ("e^{-0.7s}/s^2", [(0.7, lambda s: 1 / s ** 2)], lambda t: np.maximum(t - 0.7, 0)),
    ("(e^{-0.3s} - e^{-1.3s})/s", [(0.3, lambda s: 1 / s), (1.3, lambda s: -1 / s)],
     lambda t: H(t - 0.3) - H(t - 1.3)),
    ("Sasaki W_s", sasaki_terms(), sasaki_trajectory),
]


def rel_err(got, want):
    return np.abs(got - want).max() / np.abs(want).max()


# ------------------------------------------------------------------------- Euler (eq. 26, 27)

@pytest.mark.parametrize("m", range(0, 13))
def test_euler_coefficients_are_the_truncated_euler_transform(m):
    # eq. 26 from the definition D^n F_k = sum_i C(n, i) F_{k+i}: A_mn = sum_{j=n}^m C(j, n) 2^{m-j}
    direct = [sum(math.comb(j, n) * 2 ** (m - j) for j in range(n, m + 1)) for n in range(m + 1)]
    assert np.array_equal(L.euler_coefficients(m), np.array(direct, float))
    assert L.euler_coefficients(m)[0] == 2 ** (m + 1) - 1


def test_euler_sum_matches_repeated_forward_sums():
    rng = np.random.default_rng(1)
    F = rng.normal(size=30)
    l, m = 5, 9
    D, want = F[l - 1:].copy(), F[:l - 1].sum()
    for n in range(m + 1):                    # sum_n D^n F_l / 2^{n+1}, D = forward sum operator
        want += D[0] / 2 ** (n + 1)
        D = D[:-1] + D[1:]
    assert L.euler_sum(F, l, m) == pytest.approx(want, rel=1e-14)


def test_euler_sum_accelerates_an_alternating_series():
    n = np.arange(1, 60)
    terms = (-1.0) ** n / n                   # sum = -ln 2; 40 plain terms are only 1e-2 accurate
    assert abs(L.euler_sum(terms, 10, 30) + math.log(2)) < 1e-11
    assert abs(terms[:40].sum() + math.log(2)) > 1e-2


# ------------------------------------------------------------------------- Hosono accuracy

@pytest.mark.parametrize("name,F,f", PAIRS, ids=[p[0] for p in PAIRS])
def test_hosono_default_accuracy(name, F, f):
    assert rel_err(L.invert(F, T), f(T)) <= TOL


@pytest.mark.parametrize("name,terms,f", DELAYED, ids=[p[0] for p in DELAYED])
def test_invert_delayed_default_accuracy(name, terms, f):
    assert rel_err(L.invert_delayed(terms, T), f(T)) <= TOL


def corrected_resolution(terms, f, t):
    """What the corrected Hosono sum resolves, relative to max|f(t)|, for F = sum e^{-tau s} G.

    Bias: the next term of eq. 22 once its leading one is cancelled, e^{-4a} (f(9t) - f(5t)).
    Round-off, which e^a amplifies: f_ec(t) = e^a / t sum_n w_n Im G(s_n) over the l + m nodes,
    each G(s_n) good to a few ulps (10 eps: the pairs' few operations and the weighted sum), for
    the times t and 3t (the latter weighted e^{-2a}), per delayed piece at t - tau > 0."""
    a, l, m = L.CORRECTED_A, L.CORRECTED_L, L.CORRECTED_M
    w = np.abs(L.euler_weights(l, m))
    roundoff = np.zeros_like(t)
    for tau, G in terms:
        tt = t - tau
        on = tt > 0
        for k, weight in ((1.0, 1.0), (3.0, np.exp(-2 * a))):
            G_n = np.abs(L._evaluate(G, L.hosono_nodes(k * tt[on], a, l + m)))
            roundoff[on] += weight * np.exp(a) / (k * tt[on]) * 10 * np.finfo(float).eps * (G_n @ w)
    bias = np.exp(-4 * a) * np.abs(f(9 * t) - f(5 * t))
    return np.max(1.1 * bias + roundoff) / np.abs(f(t)).max()


@pytest.mark.parametrize("name,F,f", PAIRS, ids=[p[0] for p in PAIRS])
def test_hosono_corrected_accuracy(name, F, f):
    # eq. 22's bias cancelled: a = 9 and far less error than the plain default; what is left is
    # mostly round-off (measured 3e-14..3.8e-12 of max|f|, moving by 7 % with numpy's SIMD level)
    tol = corrected_resolution([(0.0, F)], f, T)
    assert tol <= 0.1 * TOL
    assert rel_err(L.invert(F, T, correct=True), f(T)) <= tol


@pytest.mark.parametrize("name,terms,f", DELAYED, ids=[p[0] for p in DELAYED])
def test_invert_delayed_corrected_accuracy(name, terms, f):
    tol = corrected_resolution(terms, f, T)
    assert tol <= 0.1 * TOL
    assert rel_err(L.invert_delayed(terms, T, correct=True), f(T)) <= tol


def test_whole_delayed_transform_is_poor_and_splitting_fixes_it():
    # docs/laplace.md#hosonos-method: Hosono/Euler converges slowly across e^{-tau s}; hence invert_delayed
    Ws = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s ** 3)
    assert rel_err(L.invert(Ws, T), sasaki_trajectory(T)) > 1e3 * TOL


# residues 0 or |r| >= 1e-6: a relative bound means nothing once f is subnormal (r = 5e-324)
residues = st.one_of(st.just(0.0), st.floats(1e-6, 2.0), st.floats(-2.0, -1e-6))
poles = st.lists(st.tuples(st.floats(-4.0, -0.05), st.floats(0.0, 6.0), residues),
                 min_size=1, max_size=4)


@settings(max_examples=15, deadline=None)
@given(poles)
def test_random_rational_transforms(modes):
    # F = sum_k r_k / (s - p_k) + conj, poles p = alpha + i omega in the left half-plane:
    # f = sum 2 Re(r e^{pt}) (r real, so f is real); Hosono and the line against the sum
    t = np.linspace(0.01, 3.0, 300)

    def F(s):
        return sum(r / (s - (al + 1j * om)) + r / (s - (al - 1j * om)) for al, om, r in modes)

    f = sum(2 * r * np.exp(al * t) * np.cos(om * t) for al, om, r in modes)
    scale = max(np.abs(f).max(), sum(2 * abs(r) for _, _, r in modes) * 1e-3)
    assert np.abs(L.invert(F, t) - f).max() <= 1e-8 * scale
    assert np.abs(L.invert_line(F, t, 0.5) - f).max() <= 1e-8 * scale


def test_F_is_called_on_blocks_that_make_up_the_nodes_of_eq_24():
    calls = []

    def F(s):
        calls.append(s.copy())
        return 1 / (s + 1)

    L.invert(F, T, l=7, m=5)
    assert [c.shape[1] for c in calls] == [12] * len(calls)
    assert max(c.size for c in calls) <= L.NODES_PER_CALL and len(calls) > 1
    assert np.array_equal(np.concatenate(calls), L.hosono_nodes(T, L.DEFAULT_A, 12))
    calls.clear()
    L.invert(F, T, correct=True)         # the times t, then 3t
    both = np.concatenate([T, 3 * T])
    assert np.array_equal(np.concatenate(calls),
                          L.hosono_nodes(both, L.CORRECTED_A, L.CORRECTED_L + L.CORRECTED_M))
    calls.clear()
    L.invert(F, T, l=7, m=5, times_per_call=T.size)      # what beam's memo needs: one call
    assert len(calls) == 1 and calls[0].shape == (T.size, 12)


def test_blocked_and_single_call_inversions_agree():
    F = lambda s: np.exp(-np.sqrt(s))
    whole = L.invert(F, T, times_per_call=T.size)
    # the same sums, but numpy's SIMD loops round F differently for short and long arrays and
    # BLAS may order the sums differently: equal within Hosono's round-off, ~e^a eps (module doc)
    roundoff = 4 * math.exp(L.DEFAULT_A) * np.finfo(float).eps
    for block in (1, 7, 1000):
        assert np.abs(L.invert(F, T, times_per_call=block) - whole).max() <= roundoff * np.abs(whole).max()
    with pytest.raises(ValueError, match="times_per_call"):
        L.invert(F, T, times_per_call=0)
    with pytest.raises(TypeError, match="times_per_call"):
        L.invert(F, T, method="line", sigma=1.0, times_per_call=10)


def test_hosono_nodes_follow_eq_24():
    s = L.hosono_nodes(np.array([0.5, 2.0]), 3.0, 4)
    n = np.arange(1, 5)
    assert np.allclose(s[1], (3.0 + 1j * (n - 0.5) * np.pi) / 2.0)
    terms = L.hosono_terms(lambda z: 1 / z, np.array([2.0]), 3.0, 4)
    assert np.allclose(terms[0], (-1.0) ** n * (1 / s[1]).imag)


def test_time_array_shape_is_kept():
    t = T[:12].reshape(3, 4)
    assert L.invert(lambda s: 1 / (s + 1), t).shape == (3, 4)


# ------------------------------------------------------------------------- error estimate

@pytest.mark.parametrize("a", [4.0, 6.0])
@pytest.mark.parametrize("name,F,f", [PAIRS[0], PAIRS[4], PAIRS[11]], ids=["exp", "step2nd", "t^2/2"])
def test_error_estimate_tracks_the_bias(a, name, F, f):
    t = np.linspace(0.05, 3.0, 200)
    err = L.invert(F, t, a=a) - f(t)
    est = L.hosono_error_estimate(F, t, a=a)
    # est - err = e^{-4a} (f(9t) - f(5t)) + O(e^{-6a}): the next term of eq. 22 and the bias of f(3t)
    second = np.exp(-4 * a) * (np.abs(f(9 * t)) + np.abs(f(5 * t)))
    assert np.all(np.abs(est - err) <= 1.1 * second + 1e-10 * np.abs(f(t)).max())
    assert np.abs(est - err).max() <= 0.01 * np.abs(err).max()
    assert np.abs(err).max() > 1e-7           # the bias is really there at this a


def test_error_estimate_of_delayed_terms():
    t = np.linspace(0.05, 3.0, 200)
    terms = DELAYED[3][1]
    err = L.invert_delayed(terms, t, a=5.0) - sasaki_trajectory(t)
    est = L.hosono_error_estimate(terms, t, a=5.0)
    assert np.abs(est - err).max() <= 0.01 * np.abs(err).max()


def test_value_at_the_delay():
    t = np.array([0.5, 1.0, 1.5])
    step = [(1.0, lambda s: 2 / s)]
    assert np.allclose(L.invert_delayed(step, t), [0, 1, 2])                      # mid: jump / 2
    assert np.allclose(L.invert_delayed(step, t, at_delay="right"), [0, 2, 2])
    assert np.allclose(L.invert_delayed(step, t, at_delay="left"), [0, 0, 2])


# ------------------------------------------------------------------------- validation

@pytest.mark.parametrize("t", [[0.0, 1.0], [-1.0], [1.0, np.nan], []])
def test_hosono_rejects_bad_times(t):
    with pytest.raises(ValueError, match="t"):
        L.invert(lambda s: 1 / s, t)


def test_hosono_message_names_the_line_method():
    with pytest.raises(ValueError, match=r"t > 0.*method='line'"):
        L.invert(lambda s: 1 / s, np.array([-0.5, 1.0]))


def test_non_callable_F():
    with pytest.raises(TypeError, match="callable"):
        L.invert(np.ones(3), T)
    with pytest.raises(TypeError, match="callable"):
        L.invert_line("1/s", T, 1.0)
    with pytest.raises(TypeError):
        L.invert_delayed([(1.0, 3.0)], T)


@pytest.mark.parametrize("kw,exc", [
    ({"a": -1.0}, ValueError), ({"a": float("nan")}, ValueError), ({"a": 100.0}, ValueError),
    ({"a": "12"}, TypeError), ({"l": 0}, ValueError), ({"m": -1}, ValueError),
    ({"l": 2.5}, TypeError), ({"m": True}, TypeError), ({"method": "talbot"}, ValueError),
])
def test_bad_options(kw, exc):
    with pytest.raises(exc):
        L.invert(lambda s: 1 / s, T, **kw)


def test_bad_F_output():
    with pytest.raises(ValueError, match="shape"):
        L.invert(lambda s: np.ones(3), T)
    with pytest.raises(ValueError, match="not finite"), np.errstate(over="ignore"):
        L.invert(lambda s: np.exp(s), T, a=30.0, l=400, m=1)


def test_line_options_are_checked():
    with pytest.raises(ValueError, match="sigma"):
        L.invert(lambda s: 1 / s, T, method="line")
    with pytest.raises(ValueError, match="strip"):
        L.invert_line(lambda s: 1 / s, T, -1.0, strip=(0.0, 2.0))
    with pytest.raises(ValueError, match="at_delay"):
        L.invert_delayed([(1.0, lambda s: 1 / s)], T, at_delay="middle")
    with pytest.raises(ValueError, match="sigma"):
        L.invert_delayed([(1.0, lambda s: 1 / s)], T, method="line")


# ------------------------------------------------------------------------- Bromwich line

def two_sided(t):
    """1/((s+1)(s-2)) on -1 < Re s < 2: (1/3)[1/(s-2) - 1/(s+1)] -> -(1/3)[e^{-t}H(t) + e^{2t}H(-t)]."""
    return -(np.exp(-np.abs(t)) * (t >= 0) + np.exp(2 * np.minimum(t, 0)) * (t < 0)) / 3


TT = np.linspace(-3.0, 3.0, 1201)
TL = T[::5]                                # 600 points for the (costlier) line tests


@pytest.mark.parametrize("sigma", [-0.5, 0.5, 1.9])
def test_line_two_sided_rational(sigma):
    f, info = L.invert_line(lambda s: 1 / ((s + 1) * (s - 2)), TT, sigma, strip=(-1, 2), full_output=True)
    assert rel_err(f, two_sided(TT)) <= 1e-9
    assert info["alias_estimate"] <= 1e-10 and info["truncation_estimate"] <= 1e-10


def test_line_left_of_all_poles_gives_the_anticausal_inverse():
    # 1/(s+1) for Re s < -1: -e^{-t} H(-t); it jumps at t = 0 (from -1 to 0)
    t = np.linspace(-2.0, 2.0, 401)
    want = -np.exp(-t) * (t < 0) - 0.5 * (t == 0)
    assert np.abs(L.invert_line(lambda s: 1 / (s + 1), t, -1.5) - want).max() <= 1e-9
    got = L.invert_line(lambda s: 1 / (s + 1), np.array([0.0]), -1.5, at_delay="left")
    assert got[0] == pytest.approx(-1.0, abs=1e-9)


CAUSAL_LINE = [p for p in PAIRS if p[0] in
               ("1/((s+1/2)^2+4)", "s/(s^2+9)", "arctan(1/s)", "1/s^3", "1/sqrt(s^2+1)")]


@pytest.mark.parametrize("name,F,f", CAUSAL_LINE, ids=[p[0] for p in CAUSAL_LINE])
def test_line_right_of_all_singularities_is_causal(name, F, f):
    assert rel_err(L.invert_line(F, TL, 1.0), f(TL)) <= 1e-9
    assert np.abs(L.invert_line(F, -TL, 1.0)).max() <= 1e-9 * np.abs(f(TL)).max()


def kernel_step(x):
    """int_{-inf}^x k, k = -(1/5)[e^{-3x}H(x) + e^{2x}H(-x)], the 1/((s-2)(s+3)) kernel on -3 < Re s < 2."""
    return np.where(x <= 0, -np.exp(2 * np.minimum(x, 0)) / 10, -0.1 - (1 - np.exp(-3 * np.maximum(x, 0))) / 15)


def kernel(x):
    return -(np.exp(-3 * np.maximum(x, 0)) * (x >= 0) + np.exp(2 * np.minimum(x, 0)) * (x < 0)) / 5


def seed_convolution(t):
    """(w * k)(t) by adaptive quadrature: w Sasaki's tip trajectory, k the two-sided kernel."""
    out = []
    for ti in t:
        pts = sorted({0.5, 1.0, 1.5, min(max(ti, 0.5), 1.5)})
        acc = sum(quad(lambda u: sasaki_trajectory(u) * kernel(ti - u), a, b, epsabs=1e-15, epsrel=1e-13)[0]
                  for a, b in zip(pts[:-1], pts[1:]) if b > a)
        out.append(acc + kernel_step(ti - 1.5))          # w = 1 beyond 1.5 s
    return np.array(out)


K = lambda s: 1 / ((s - 2) * (s + 3))
WS = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 / (0.25 * s ** 3)
TS = np.linspace(-2.0, 4.0, 241)


def test_line_sasaki_trajectory_through_two_sided_kernel():
    want = seed_convolution(TS)
    split = L.invert_delayed(sasaki_terms(K), TS, method="line", sigma=1.0)
    whole = L.invert_line(lambda s: WS(s) * K(s), TS, 1.0, delays=(0.5, 1.0, 1.5), strip=(0, 2))
    assert rel_err(split, want) <= 1e-9
    assert rel_err(whole, want) <= 1e-9
    assert np.abs(want[TS < 0.5]).max() > 1e-3            # the anticausal part before the move


def test_line_slow_decay_with_delays():
    # s^3 W_s K decays like 1/s^2 and oscillates: its inverse is 4 sum_j c_j k(t - tau_j) (kinks)
    F = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 * 4 * K(s)
    want = 4 * (kernel(TS - 0.5) - 2 * kernel(TS - 1.0) + kernel(TS - 1.5))
    got = L.invert_line(F, TS, 1.0, delays=(0.5, 1.0, 1.5))
    assert rel_err(got, want) <= 1e-7
    # s^2 W_s K: bang-bang acceleration through the kernel, 1/s^3
    F2 = lambda s: np.exp(-0.5 * s) * (1 - np.exp(-0.5 * s)) ** 2 * 4 / s * K(s)
    want2 = 4 * (kernel_step(TS - 0.5) - 2 * kernel_step(TS - 1.0) + kernel_step(TS - 1.5))
    assert rel_err(L.invert_line(F2, TS, 1.0, delays=(0.5, 1.0, 1.5)), want2) <= 1e-7


def test_line_delayed_pieces_live_before_their_delay():
    # e^{-s}/(s-2) on Re s < 2: -e^{2(t-1)} H(1 - t), nonzero only before the delay
    t = np.linspace(-1.0, 3.0, 401)
    got = L.invert_delayed([(1.0, lambda s: 1 / (s - 2))], t, method="line", sigma=0.0)
    want = -np.exp(2 * np.minimum(t - 1, 0)) * (t < 1) - 0.5 * (t == 1)
    assert np.abs(got - want).max() <= 1e-9


def test_line_and_hosono_agree_on_causal_delayed_terms():
    terms = DELAYED[2][1]
    assert np.abs(L.invert_delayed(terms, TL, method="line", sigma=0.5)
                  - L.invert_delayed(terms, TL)).max() <= 1e-8


def test_line_tolerance_controls_the_work():
    F = lambda s: 1 / ((s + 1) * (s - 2))
    loose, i1 = L.invert_line(F, TT, 0.5, tol=1e-8, full_output=True)
    tight, i2 = L.invert_line(F, TT, 0.5, tol=1e-12, full_output=True)
    assert i1["nodes"] < i2["nodes"]
    for f, info in ((loose, i1), (tight, i2)):
        # the refinement estimates are conservative: the coarser grids are the ones measured
        assert rel_err(f, two_sided(TT)) <= max(info["alias_estimate"], info["truncation_estimate"])
    assert rel_err(tight, two_sided(TT)) <= 1e-12 < rel_err(loose, two_sided(TT))


def test_line_warns_when_the_tolerance_is_out_of_reach():
    # s^-1/2 is outside the integer-power asymptote: plain truncation, slow convergence
    with pytest.warns(RuntimeWarning, match="not reached"):
        L.invert_line(lambda s: 1 / np.sqrt(s), T[::100], 1.0, max_nodes=2 ** 14)


HALF = [p for p in PAIRS if p[0] in ("s^-1/2", "exp(-1/s)/sqrt(s)", "1/s^2")]


@pytest.mark.parametrize("name,F,f", HALF, ids=[p[0] for p in HALF])
def test_line_half_powers(name, F, f):
    # s^{-1/2} tails: the half-power asymptote (t^{-1/2} e^{pt} / Gamma(1/2)) takes them
    assert rel_err(L.invert_line(F, TL, 1.0, powers="half"), f(TL)) <= 1e-9


def test_line_half_powers_delayed_and_singular_at_the_delay():
    t = np.array([0.5, 1.0, 1.0 + 1e-3, 2.0])
    got = L.invert_line(lambda s: np.exp(-s) / np.sqrt(s), t, 1.0, delays=(1.0,), powers="half")
    want = np.array([0.0, np.inf, 1 / np.sqrt(np.pi * 1e-3), 1 / np.sqrt(np.pi)])
    assert got[1] == np.inf
    assert np.allclose(got[[0, 2, 3]], want[[0, 2, 3]], rtol=1e-9, atol=1e-10)


def test_line_half_powers_finite_at_a_kink():
    # e^{-s}/s^2 has no s^{-1/2} term: the sample at the delay stays finite (0) with powers="half"
    t = np.array([0.5, 1.0, 2.0])
    got = L.invert_line(lambda s: np.exp(-s) / s ** 2, t, 1.0, delays=(1.0,), powers="half")
    assert np.allclose(got, [0.0, 0.0, 1.0], atol=1e-9)


def test_invert_dispatches_to_the_line():
    t = np.linspace(-1, 1, 21)
    a = L.invert(lambda s: 1 / ((s + 1) * (s - 2)), t, method="line", sigma=0.5, strip=(-1, 2))
    assert rel_err(a, two_sided(t)) <= 1e-9
