"""Sample grids in time: the one rounding rule for "from start to end in steps of period".

A span that is a whole number of periods gives that number of steps; every grid of the
project (the inverse's and the loop's over `task.end_time`, a schedule over its waypoints)
rounds span / period to the nearest integer. For every config in host/configs the spans are
whole multiples of their periods, so rounding and `floor(span / period + 1e-9)` (the rule two
grids used before) give the same grids (tests/host/test_timegrid.py).
"""

from __future__ import annotations

import numpy as np

__all__ = ["steps", "time_grid", "inverse_grid", "loop_grid"]


def steps(span: float, period: float) -> int:
    """Whole periods in `span` (s / s), rounded to the nearest integer."""
    return int(round(span / period))


def time_grid(end: float, period: float, start: float = 0.0) -> np.ndarray:
    """Sample times start, start + period, ..., end (inclusive, rounded to whole periods)."""
    return start + period * np.arange(steps(end - start, period) + 1)


def inverse_grid(cfg) -> np.ndarray:
    """The tables' grid of a rack_arm config: 0, inverse.sample_period, ..., task.end_time."""
    return time_grid(cfg.task.end_time, cfg.inverse.sample_period)


def loop_grid(cfg) -> np.ndarray:
    """The control loop's grid of a rack_arm config: 0, loop.sample_period, ..., task.end_time."""
    return time_grid(cfg.task.end_time, cfg.loop.sample_period)
