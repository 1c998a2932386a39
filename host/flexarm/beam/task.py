"""The task: desired tip move and tip loads (Sasaki & Inooka Fig. 2, 3), as Laplace transforms (whole,
or split into delayed pieces) and in time, exact or band-limited."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Piece",
    "tip_move_pieces",
    "ramp_pieces",
    "tip_move_transform",
    "ramp_transform",
    "tip_move",
    "ramp",
    "task_transforms",
    "band_limit",
    "task_delays",
]


@dataclass(frozen=True)
class Piece:
    """One delay-split term coef * exp(-delay s) / s**power of a task transform (SI)."""

    delay: float
    coef: float
    power: int

    def __call__(self, s):
        """The term without its delay factor: coef / s**power."""
        return self.coef / np.asarray(s, dtype=complex) ** self.power


def tip_move_pieces(task) -> list[Piece]:
    """Bang-bang tip move stroke e^{-t0 s}(1 - e^{-T s})^2 / (T^2 s^3), T = duration/2, split
    into its three delayed 1/s^3 terms."""
    T = task.move_duration / 2.0
    k = task.stroke / T**2
    t0 = task.move_start
    return [Piece(t0, k, 3), Piece(t0 + T, -2.0 * k, 3), Piece(t0 + 2 * T, k, 3)]


def ramp_pieces(amplitude: float, onset: float, rise: float) -> list[Piece]:
    """Load ramp amplitude e^{-onset s}(1 - e^{-rise s}) / (rise s^2), split into two terms."""
    k = amplitude / rise
    return [Piece(onset, k, 2), Piece(onset + rise, -k, 2)]


def _delay_factor(delay: float, s, omega_c: float | None):
    """exp(-delay s), times the band limit exp((s/omega_c)^2) when omega_c is given, combined in
    one exponent so that neither factor overflows alone on Hosono's nodes (Re s up to a/dt)."""
    expo = -delay * s
    if omega_c is not None:
        expo = expo + (s / omega_c) ** 2
    return np.exp(expo)


def tip_move_transform(task, s, omega_c: float | None = None):
    """Laplace transform of the desired tip position, m s (whole, delays kept); with `omega_c`
    (rad/s) times the band limit exp((s/omega_c)^2)."""
    s = np.asarray(s, dtype=complex)
    T = task.move_duration / 2.0
    return task.stroke * _delay_factor(task.move_start, s, omega_c) * np.expm1(-T * s) ** 2 / (T**2 * s**3)


def ramp_transform(amplitude: float, onset: float, rise: float, s, omega_c: float | None = None):
    """Laplace transform of a load ramped from 0 at `onset` to `amplitude` at onset + rise
    (with `omega_c`: times the band limit)."""
    s = np.asarray(s, dtype=complex)
    return -amplitude * _delay_factor(onset, s, omega_c) * np.expm1(-rise * s) / (rise * s**2)


def _smoothed_power(t, delay: float, k: int, omega_c: float | None):
    """(t - delay)_+^k / k!, or its convolution with the Gaussian of the band limit
    exp((s/omega_c)^2) (std sg = sqrt(2)/omega_c): closed forms in Phi(z), phi(z), z = (t-delay)/sg."""
    x = np.asarray(t, dtype=float) - delay
    if omega_c is None:
        xp = np.maximum(x, 0.0)
        return (x >= 0).astype(float) if k == 0 else xp**k / math.factorial(k)
    from scipy.special import ndtr

    sg = math.sqrt(2.0) / omega_c
    z = x / sg
    Phi, phi = ndtr(z), np.exp(-0.5 * z**2) / math.sqrt(2 * math.pi)
    if k == 0:
        return Phi
    if k == 1:
        return sg * (z * Phi + phi)
    if k == 2:
        return sg**2 * ((z**2 + 1) * Phi + z * phi) / 2
    raise ValueError("k must be 0, 1 or 2")


def tip_move(task, t, omega_c: float | None = None):
    """Desired tip position, velocity and acceleration at times t (m, m/s, m/s^2); with
    `omega_c` the band-limited path (Gaussian-smoothed) that the inverse tracks."""
    t = np.asarray(t, dtype=float)
    x = np.zeros_like(t)
    xd = np.zeros_like(t)
    xdd = np.zeros_like(t)
    for p in tip_move_pieces(task):
        x += p.coef * _smoothed_power(t, p.delay, 2, omega_c)
        xd += p.coef * _smoothed_power(t, p.delay, 1, omega_c)
        xdd += p.coef * _smoothed_power(t, p.delay, 0, omega_c)
    return x, xd, xdd


def ramp(amplitude: float, onset: float, rise: float, t, omega_c: float | None = None):
    """Load ramp at times t (its own unit); with `omega_c` the band-limited ramp."""
    return sum(
        p.coef * _smoothed_power(t, p.delay, 1, omega_c) for p in ramp_pieces(amplitude, onset, rise)
    ) + np.zeros(np.shape(t))


def task_transforms(task, s, omega_c: float | None = None):
    """(tip position m s, tip force N s, tip moment N m s) transforms of `cfg.task` at s; with
    `omega_c` (rad/s) each is multiplied by the Gaussian band limit exp((s/omega_c)^2)."""
    return (
        tip_move_transform(task, s, omega_c),
        ramp_transform(task.force_amplitude, task.force_onset, task.force_rise, s, omega_c),
        ramp_transform(task.moment_amplitude, task.moment_onset, task.moment_rise, s, omega_c),
    )


def band_limit(cfg) -> float:
    """omega_c = 2 pi cfg.inverse.bandwidth (rad/s) of the Gaussian band limit exp((s/omega_c)^2).

    Why: with Kelvin-Voigt damping |u(i omega)| per tip metre grows like
    exp(0.92 (omega T0/eta)^(1/4)) while a move with jumps in acceleration decays only like
    omega^-3, so the exact inverse does not exist (the Bromwich integral diverges; truncated
    series give answers that depend on the number of terms). The band limit makes it the exact
    inverse of the task convolved with a Gaussian of std sqrt(2)/omega_c in time; it is entire,
    so every contour gives the same function."""
    return 2.0 * math.pi * cfg.inverse.bandwidth


def task_delays(task) -> tuple:
    """All delays of the task's transforms (for the line method's asymptote fit)."""
    pieces = (
        tip_move_pieces(task)
        + ramp_pieces(task.force_amplitude, task.force_onset, task.force_rise)
        + ramp_pieces(task.moment_amplitude, task.moment_onset, task.moment_rise)
    )
    return tuple(sorted({p.delay for p in pieces}))
