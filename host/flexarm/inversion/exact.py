"""The exact distributed model of the rack arm's beam, as far as the lambda-output needs it.

Absolute lateral displacement W(xi, s), xi = r/l, of the Euler-Bernoulli beam with Kelvin-Voigt
damping, EI* = EI (1 + c s): W'''' = beta^4 W (xi-derivatives), beta^4 = -rho A l^4 s^2 / EI*.
Conditions: W'(0) = 0 (clamped on the carriage), tip moment EI*/l^2 W''(1) + J_p s^2/l W'(1) = M,
tip shear EI*/l^3 W'''(1) - M_p s^2 W(1) = -F (Sasaki & Inooka eq. 4-5). Written in the bounded basis
e^{kappa_i (xi - rho_i)}, kappa_i = beta {1, -1, i, -i}, rho_i = 1 where Re kappa_i > 0, so that
every entry is O(1).

* `point_zeros`: zeros of y_lam(s)/u(s). The carriage dynamics and the drive only multiply by a
  factor without zeros there, so they are the s where the base can move (X != 0) while the point
  at lam stays still: the undamped beam with W(lam) = 0 instead of the base condition.
* `lambda_reference`: the bounded (two-sided) solution y_lam(t) = W(lam, t) when the tip follows
  the task's move under the task's loads: quasi-static part plus a dynamic part computed on the
  imaginary axis (FFT). An independent route to beam.inverse_dynamics' y at r = lam l.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..loads import load_ramp, load_ramp_rate
from ..section import beam_section

__all__ = ["point_zeros", "zero_locus", "lambda_reference"]


def _kappas(beta):
    beta = np.asarray(beta, dtype=complex)
    k = beta[..., None] * np.array([1, -1, 1j, -1j])
    rho = (k.real > 0).astype(float)
    return k, rho


def _rows(beta, xi, order):
    """order-th xi-derivative of the bounded basis at xi, divided by |beta|^order; shape (..., 4)."""
    k, rho = _kappas(beta)
    scale = np.maximum(np.abs(np.asarray(beta)), 1e-300)[..., None]
    return (k / scale) ** order * np.exp(k * (xi - rho))


# ---------------------------------------------------------------------------------------------
# Zeros of the point transfer function (undamped).


def _zero_matrix(zeta, lam, mu, j):
    """Boundary matrix of W'(0) = 0, tip moment and shear (no loads), W(lam) = 0, at beta^4 = zeta
    (zeta = -rho A l^4 s^2 / EI: > 0 on the imaginary axis, < 0 on the real axis). In rows scaled
    by |beta|^-k: W''(1) - j zeta W'(1) = 0 and W'''(1) + mu zeta W(1) = 0. Vectorised in zeta."""
    zeta = np.asarray(zeta, dtype=complex)
    beta = np.sqrt(np.sqrt(zeta))
    ab = np.abs(beta)[..., None]
    z = zeta[..., None]
    return np.stack(
        [
            _rows(beta, 0.0, 1),
            _rows(beta, 1.0, 2) - j * z / ab * _rows(beta, 1.0, 1),
            _rows(beta, 1.0, 3) + mu * z / ab**3 * _rows(beta, 1.0, 0),
            _rows(beta, lam, 0),
        ],
        axis=-2,
    )


def _zero_function(zeta, lam, mu, j):
    """A real function of zeta (up to a positive factor) whose zeros are the point's zeros.

    With kappa_i^4 = zeta, e^{kappa xi} = sum_m kappa^m K_m(xi) in the Krylov functions K_m,
    which are entire in zeta with real coefficients; the determinant in the Krylov basis is real
    for real zeta. The bounded basis is that basis times the Vandermonde matrix of the kappa_i and
    diag(e^{-kappa_i rho_i}): dividing by the phase of both leaves the Krylov determinant times a
    positive number. Returns (real part, imaginary part); the latter is rounding only.
    """
    zeta = np.asarray(zeta, dtype=complex)
    beta = np.sqrt(np.sqrt(zeta))
    k, rho = _kappas(beta)
    d = np.linalg.det(_zero_matrix(zeta, lam, mu, j))
    phase = np.exp(-1j * np.imag(np.sum(k * rho, axis=-1)))
    vandermonde = np.prod([k[..., b] - k[..., a] for a in range(4) for b in range(a + 1, 4)], axis=0)
    val = d / phase / (vandermonde / np.abs(vandermonde))
    return val.real, val.imag


def point_zeros(cfg, lam, kind="real", beta_max=40.0, step=0.01, first_only=False):
    """Zeros of y_lam(s)/u(s) of the undamped distributed beam with |beta| <= beta_max.

    kind "real": s > 0 (the non-minimum-phase zeros; -s is a zero too); kind "imaginary":
    s = i omega, omega > 0. Returns the zeros in rad/s (real s, or omega), ascending;
    first_only: just the smallest (the same number, one root solve instead of all of them).
    """
    sec = beam_section(cfg.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    mu = cfg.payload.mass / (rhoA * l)
    j = cfg.payload.inertia / (rhoA * l**3)
    sign = -1.0 if kind == "real" else 1.0

    def f(x):
        return float(_zero_function(sign * x**4, lam, mu, j)[0])

    xs = np.arange(step, beta_max, step)
    vals = _zero_function(sign * xs**4, lam, mu, j)[0]
    (change,) = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))
    roots = [brentq(f, xs[i], xs[i + 1], xtol=1e-13) for i in change[: 1 if first_only else None]]
    T0 = np.sqrt(rhoA * l**4 / EI)
    return np.array(roots) ** 2 / T0


def zero_locus(cfg, lams, beta_max=40.0):
    """For each lam: (smallest real zero s > 0 or nan, smallest imaginary zero omega or nan)."""
    out = []
    for lam in lams:
        r = point_zeros(cfg, lam, "real", beta_max, first_only=True)
        i = point_zeros(cfg, lam, "imaginary", beta_max, first_only=True)
        out.append((r[0] if r.size else np.nan, i[0] if i.size else np.nan))
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# The exact lambda-output reference (bounded two-sided solution).


def _static_point(lam, EI, l):
    """W(lam) per unit tip displacement, tip force and tip moment, statically (W'(0) = 0,
    W(1) = tip, EI/l^2 W''(1) = M, EI/l^3 W'''(1) = -F)."""
    # W = a0 + a2 xi^2 + a3 xi^3 (a1 = 0): W'' = 2 a2 + 6 a3 xi, W''' = 6 a3
    out = []
    for tip, F, M in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
        a3 = -F * l**3 / (6 * EI)
        a2 = (M * l**2 / EI - 6 * a3) / 2
        a0 = tip - a2 - a3
        out.append(a0 + a2 * lam**2 + a3 * lam**3)
    return np.array(out)


def _dynamic_point(s, lams, cfg):
    """W(lam_k, s) per unit tip displacement, F and M (arrays (len(s), len(lams), 3))."""
    sec = beam_section(cfg.beam)
    EI, rhoA, l = sec.EI, sec.rhoA, sec.length
    c = cfg.beam.kelvin_voigt
    Mp, Jp = cfg.payload.mass, cfg.payload.inertia
    EIs = EI * (1 + c * s)
    zeta = -rhoA * l**4 * s**2 / EIs
    beta = np.sqrt(np.sqrt(zeta.astype(complex)))
    ab = np.abs(beta)[:, None]
    A = np.stack(
        [
            _rows(beta, 0.0, 1),
            (EIs / l**2)[:, None] * _rows(beta, 1.0, 2) * ab**2 + (Jp * s**2 / l)[:, None] * _rows(beta, 1.0, 1) * ab,
            (EIs / l**3)[:, None] * _rows(beta, 1.0, 3) * ab**3 - (Mp * s**2)[:, None] * _rows(beta, 1.0, 0),
            _rows(beta, 1.0, 0),
        ],
        axis=1,
    )
    rhs = np.zeros((s.size, 4, 3), dtype=complex)
    rhs[:, 3, 0] = 1.0  # tip displacement
    rhs[:, 2, 1] = -1.0  # tip force
    rhs[:, 1, 2] = 1.0  # tip moment
    coef = np.linalg.solve(A, rhs)  # (S, 4, 3)
    rows = np.stack([_rows(beta, lam, 0) for lam in lams], axis=1)  # (S, L, 4)
    return np.einsum("slb,sbk->slk", rows, coef)


def _task_signals(cfg):
    """The task section and the acceleration of its bang-bang tip move (4 stroke / T^2)."""
    k = cfg.task
    accel = 4 * k.stroke / k.move_duration**2
    return k, accel


def lambda_reference(cfg, lams, t, oversample=4, pad=2.0, bandwidth=None):
    """Exact y, y', y'' (arrays (len(lams), len(t))) of the points at lams when the tip follows the
    task's bang-bang move under the task's tip force and moment ramps.

    y = quasi-static part (static beam shape under the instantaneous tip position and loads) +
    dynamic part IFFT[(H(i w) - H(0)) / (i w)^2 * spectrum of the second derivatives], on a
    periodic grid `pad` seconds longer than the horizon on each side (the two-sided kernel
    decays with the tip's real zeros, tens of ms). With Kelvin-Voigt damping |H(i w)| grows
    without bound (the damped inverse of a jump in acceleration does not exist), so the
    whole solution carries a Gaussian band limit exp(-(w/w_c)^2), w_c = `bandwidth` (rad/s;
    default 2 pi inverse.bandwidth, the window of beam.inverse_dynamics; pi/2 / inverse.sample_period
    if the config has none). The quasi-static part gets it as the equivalent Gaussian smoothing
    in time (standard deviation sqrt 2 / w_c).
    """
    from .profiles import bang_bang

    sec = beam_section(cfg.beam)
    EI, l = sec.EI, sec.length
    lams = np.atleast_1d(np.asarray(lams, dtype=float))
    k, accel = _task_signals(cfg)
    if bandwidth is None:
        bw_hz = cfg.inverse["bandwidth"] if "bandwidth" in cfg.inverse else None  # noqa: SIM401 (no .get)
        bandwidth = 2 * np.pi * bw_hz if bw_hz else 0.5 * np.pi / cfg.inverse.sample_period
    wc = bandwidth
    dt = (t[1] - t[0]) / oversample
    t_lo = t[0] - pad
    N = int(np.ceil((t[-1] - t[0] + 2 * pad) / dt))
    N += N % 2
    w = 2 * np.pi * np.fft.rfftfreq(N, dt)
    w[0] = 1e-6 * w[1]
    s = 1j * w

    def edges(times, weights):
        """Spectrum of a sum of weighted unit impulses (time origin t_lo)."""
        return sum(wt * np.exp(-1j * w * (tt - t_lo)) for tt, wt in zip(times, weights))

    t0, T = k.move_start, k.move_duration
    # spectra of tip'', F'', M'': bang-bang boxes and the ramps' impulse pairs
    spectra = np.stack(
        [
            accel * edges((t0, t0 + T / 2, t0 + T), (1, -2, 1)) / (1j * w),
            k.force_amplitude / k.force_rise * edges((k.force_onset, k.force_onset + k.force_rise), (1, -1)),
            k.moment_amplitude / k.moment_rise * edges((k.moment_onset, k.moment_onset + k.moment_rise), (1, -1)),
        ],
        axis=-1,
    )  # (S, 3)
    window = np.exp(-((w / wc) ** 2))
    H = _dynamic_point(s, lams, cfg)  # (S, L, 3)
    H0 = np.stack([_static_point(x, EI, l) for x in lams])  # (L, 3)
    # s -> 0 (the basis is degenerate there, so use the limit): the loads' kernels are the static
    # compliance over EI (1 + c s), so (H - H0)/s^2 ~ -c H0/s, while F'', M'' ~ i w x amplitude:
    # the DC of the dynamic part is the Kelvin-Voigt creep lag -c (H0_F F + H0_M M).
    spectra[0] = 0.0
    dyn = np.einsum("slk,sk->sl", (H - H0[None]) / (s[:, None, None] ** 2), spectra) * window[:, None]
    dyn[0] = -cfg.beam.kelvin_voigt * (H0[:, 1] * k.force_amplitude + H0[:, 2] * k.moment_amplitude)
    full_dd = np.einsum("slk,sk->sl", H, spectra) * window[:, None]
    idx = np.rint((t - t_lo) / dt).astype(int)

    def back(spec):
        return np.fft.irfft(spec / dt, n=N, axis=0)[idx].T  # (L, len(t))

    tip = bang_bang(t, t0, T, accel)

    def ramp(on, rise):
        return load_ramp(t, 1.0, on, rise), load_ramp_rate(t, 1.0, on, rise)

    Fr, Mr = ramp(k.force_onset, k.force_rise), ramp(k.moment_onset, k.moment_rise)
    res = []
    for order in range(2):
        qs = (
            H0[:, 0:1] * tip[order]
            + H0[:, 1:2] * k.force_amplitude * Fr[order]
            + H0[:, 2:3] * k.moment_amplitude * Mr[order]
        )
        res.append(_gaussian_smooth(qs, t[1] - t[0], np.sqrt(2) / wc) + back(dyn * s[:, None] ** order))
    res.append(back(full_dd))
    return res[0], res[1], res[2]


def _gaussian_smooth(x, dt, sigma):
    """Convolve each row of x (sampled at dt, constant beyond its ends) with a unit Gaussian."""
    half = int(np.ceil(6 * sigma / dt))
    if half < 1:
        return x
    g = np.exp(-0.5 * (np.arange(-half, half + 1) * dt / sigma) ** 2)
    g /= g.sum()
    padded = np.concatenate([np.repeat(x[:, :1], half, axis=1), x, np.repeat(x[:, -1:], half, axis=1)], axis=1)
    return np.stack([np.convolve(row, g, mode="valid") for row in padded])
