"""Desired output profiles: the bang-bang acceleration move of both De Luca's and Sasaki's task."""

from __future__ import annotations

import numpy as np

__all__ = ["bang_bang", "bang_bang_breakpoints"]


def bang_bang(t, start, duration, accel):
    """(y, y', y'') of a symmetric bang-bang move: +accel for duration/2, then -accel.

    Half-open pieces [start, start + T/2), [start + T/2, start + T); travel accel T^2 / 4.
    """
    t = np.asarray(t, dtype=float)
    T = duration
    tau = np.clip(t - start, 0.0, T)
    half = T / 2
    first = tau < half
    y = np.where(first, 0.5 * accel * tau**2, accel * half**2 - 0.5 * accel * (T - tau) ** 2)
    yd = np.where(first, accel * tau, accel * (T - tau))
    ydd = np.where(
        (t >= start) & (t < start + half), accel, np.where((t >= start + half) & (t < start + T), -accel, 0.0)
    )
    return y, yd, ydd


def bang_bang_breakpoints(start, duration):
    """Times where the bang-bang acceleration jumps."""
    return (start, start + duration / 2, start + duration)
