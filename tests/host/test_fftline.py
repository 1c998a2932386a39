"""flexarm.fftline against closed-form two-sided inverses of band-limited transforms."""

import math

import numpy as np
import pytest
from scipy.special import erfc

from flexarm import fftline

WC = 40.0                       # rad/s, band limit exp((s/WC)^2)
V = 2.0 / WC**2                 # variance of its Gaussian in time
TAU = 1.0                       # delay of every test transform
T = np.arange(-1.0, 4.0 + 1e-9, 2e-3)


def Phi(z):
    return 0.5 * erfc(-np.asarray(z) / math.sqrt(2.0))


def pole_inverse(p, x, anticausal: bool):
    """Two-sided inverse of exp(V s^2/2)/(s - p) at x: the Gaussian-smoothed -e^{px}H(-x)
    (line left of p) or e^{px}H(x) (line right of p); p may be complex."""
    sg = math.sqrt(V)
    if anticausal:
        return -np.exp(p * x + p * p * V / 2) * Phi(-(x + p * V) / sg)
    return np.exp(p * x + p * p * V / 2) * Phi((x + p * V) / sg)


def rational_pair(rhp, lhp, gain=1.0, step=True):
    """F(s) = gain exp(V s^2/2 - TAU s) / (s prod(s - p)) for the poles rhp (anticausal) and lhp
    (causal, complex ones with their conjugates), and its inverse f(t) by partial fractions;
    step=False leaves out the 1/s."""
    poles = [complex(p) for p in rhp] + [complex(p) for p in lhp]
    poles += [complex(p).conjugate() for p in lhp if complex(p).imag != 0]
    kinds = [True] * len(rhp) + [False] * (len(poles) - len(rhp))

    def F(s):
        out = gain * np.exp(V * s**2 / 2 - TAU * s) / (s if step else 1.0)
        for p in poles:
            out = out / (s - p)
        return out

    def f(t):
        x = np.asarray(t, dtype=float) - TAU
        total = np.zeros(x.shape, complex)
        if step:
            total += gain / np.prod([-p for p in poles]) * Phi(x / math.sqrt(V))
        for k, (p, anti) in enumerate(zip(poles, kinds)):
            c = gain / ((p if step else 1.0) * np.prod([p - q for j, q in enumerate(poles) if j != k]))
            total = total + c * pole_inverse(p, x, anti)
        return total.real

    return F, f


CASES = [
    ("RHP 4, LHP 3", [4.0], [-3.0], (-3.0, 4.0)),
    ("RHP 2 and 9, LHP 5", [2.0, 9.0], [-5.0], (-5.0, 2.0)),
    ("RHP 6, damped pair -1.5 +- 8i", [6.0], [-1.5 + 8j], (-1.5, 6.0)),
]


@pytest.mark.parametrize("name,rhp,lhp,strip", CASES, ids=[c[0] for c in CASES])
def test_two_sided_band_limited_rational(name, rhp, lhp, strip):
    F, f = rational_pair(rhp, lhp, gain=10.0)
    got, info = fftline.invert_fft(F, T, strip=strip, events=(TAU, TAU), omega_c=WC)
    want = f(T)
    err = np.abs(got[0] - want).max()
    assert info["fft"] and info["tolerance_met"]
    assert err <= 1e-12 * np.abs(want).max()
    # the estimates bound what is left (the reference's own round-off is ~ eps max|f|)
    bound = info["alias_estimate"] + info["truncation_estimate"] + info["roundoff_estimate"]
    assert err <= bound[0] + 4 * np.finfo(float).eps * np.abs(want).max()
    assert info["residue_at_zero"][0] == pytest.approx(10.0 / np.prod([-complex(p) for p in rhp + lhp + [
        complex(p).conjugate() for p in lhp if complex(p).imag]]).real, rel=1e-12)


def test_several_columns_and_the_direct_sum():
    """Columns are inverted independently; off the uniform grid the direct sum gives the same."""
    F1, f1 = rational_pair([4.0], [-3.0])
    F2, f2 = rational_pair([6.0], [-1.5 + 8j], gain=-3.0)
    both = lambda s: np.stack([F1(s), F2(s)], axis=1)       # noqa: E731
    got, info = fftline.invert_fft(both, T, strip=(-1.5, 4.0), events=(TAU, TAU), omega_c=WC)
    assert got.shape == (2, T.size) and info["fft"]
    for g, f in zip(got, (f1, f2)):
        assert np.abs(g - f(T)).max() <= 1e-12 * np.abs(f(T)).max()
    rng = np.random.default_rng(3)
    tj = np.sort(rng.uniform(-1.0, 4.0, 700))
    direct, dinfo = fftline.invert_fft(both, tj, strip=(-1.5, 4.0), events=(TAU, TAU), omega_c=WC)
    assert not dinfo["fft"]
    for g, f in zip(direct, (f1, f2)):
        assert np.abs(g - f(tj)).max() <= 1e-12 * np.abs(f(tj)).max()


def test_fft_and_direct_sum_agree_on_the_same_nodes():
    rng = np.random.default_rng(7)
    vals = rng.normal(size=(301, 2)) + 1j * rng.normal(size=(301, 2))
    vals[0] = vals[0].real
    dt = 0.01
    t = 0.3 + dt * np.arange(150)
    h = 2 * np.pi / (200 * dt)                 # period of 200 samples; 301 nodes fold onto them
    fast = fftline.trapezoid_sum(vals, h, 0.2, t, grid=(0.3, dt))
    slow = fftline.trapezoid_sum(vals, h, 0.2, t)
    w = h * np.arange(301)
    ref = h / np.pi * np.exp(0.2 * t) * ((vals[1:, :, None] * np.exp(1j * np.outer(w[1:], t))[:, None, :]).sum(0).real
                                         + 0.5 * vals[0, :, None].real)
    # sums of 301 terms: round-off ~ eps sqrt(301) (h/pi) e^{sigma t} sum |v|
    tol = 4 * np.finfo(float).eps * math.sqrt(301) * h / np.pi * np.exp(0.2 * t.max()) * np.abs(vals).sum(0).max()
    np.testing.assert_allclose(fast, ref, atol=tol)
    np.testing.assert_allclose(slow, ref, atol=tol)


def test_slow_decay_after_the_events_grows_the_period():
    """The strip claims a fast causal decay (|a1| = 50) but the pole is at -0.8: the first period
    is too short, the aliasing estimate says so and the period is doubled until it is met."""
    F, f = rational_pair([4.0], [-0.8])
    got, info = fftline.invert_fft(F, T, strip=(-50.0, 4.0), events=(TAU, TAU), omega_c=WC)
    first = 2 * (info["support_s"][1] - info["support_s"][0])
    assert info["tolerance_met"] and info["period_s"] >= 4 * first
    assert np.abs(got[0] - f(T)).max() <= 1e-12 * np.abs(f(T)).max()


def test_aliasing_estimate_bounds_the_error_when_the_budget_stops_it():
    F, f = rational_pair([4.0], [-0.8])
    got, info = fftline.invert_fft(F, T, strip=(-50.0, 4.0), events=(TAU, TAU), omega_c=WC,
                                   max_nodes=1000)
    err = np.abs(got[0] - f(T)).max()
    assert not info["tolerance_met"]
    assert err > 1e-9 * np.abs(f(T)).max()          # the short period really aliases
    assert err <= info["alias_estimate"][0]


def test_truncation_estimate_bounds_the_error_when_the_budget_stops_it():
    F, f = rational_pair([4.0], [-3.0])
    got, info = fftline.invert_fft(F, T, strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=WC,
                                   cover=3.0, max_nodes=1)
    err = np.abs(got[0] - f(T)).max()
    assert not info["tolerance_met"] and info["cutoff_rad_per_s"] == pytest.approx(3 * WC, rel=0.01)
    assert err > 1e-6 * np.abs(f(T)).max()
    assert err <= info["truncation_estimate"][0] + info["alias_estimate"][0]


def test_a_pole_inside_the_residue_circle_is_reported():
    """A pole at 0.05 that the strip (a2 = 4) does not admit, inside the residue circle (radius
    min(0.05 min(a2, -a1), 0.1/tau) = 0.1): the two circles disagree."""
    F, _ = rational_pair([0.05], [-3.0])
    _, info = fftline.invert_fft(F, T, strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=WC)
    assert not info["tolerance_met"]
    assert info["residue_check"][0] > 1e-3 * abs(info["residue_at_zero"][0])


def test_without_a_pole_at_zero():
    F, f = rational_pair([4.0], [-1.5 + 8j], gain=30.0, step=False)
    got, info = fftline.invert_fft(F, T, strip=(-1.5, 4.0), events=(TAU, TAU), omega_c=WC, pole_at_zero=False)
    assert "residue_at_zero" not in info and info["tolerance_met"]
    assert np.abs(got[0] - f(T)).max() <= 1e-12 * np.abs(f(T)).max()


def test_bad_input():
    F, _ = rational_pair([4.0], [-3.0])
    with pytest.raises(ValueError, match="imaginary axis"):
        fftline.invert_fft(F, T, strip=(0.5, 4.0), events=(TAU, TAU), omega_c=WC)
    with pytest.raises(ValueError, match="non-empty 1-D"):
        fftline.invert_fft(F, np.array([]), strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=WC)
    with pytest.raises(ValueError, match="omega_c"):
        fftline.invert_fft(F, T, strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=0.0)
    with pytest.raises(ValueError, match="not finite at .* node"):
        fftline.invert_fft(lambda s: F(s) * np.where(s.imag > 100, np.nan, 1.0), T,
                           strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=WC)
    with pytest.raises(ValueError, match="shape"):
        fftline.invert_fft(lambda s: F(s)[:-1], T, strip=(-3.0, 4.0), events=(TAU, TAU), omega_c=WC)
