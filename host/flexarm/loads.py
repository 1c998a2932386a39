"""The task's tip loads in time: a ramp from 0 at `onset` to `amplitude` at onset + rise.

The Laplace-domain form of the same ramp (and its band-limited version) is in
`flexarm.beam.task`; this module is the time-domain one that the quasi-static correction,
the reduced-order references and the firmware model checks share.
"""

from __future__ import annotations

import numpy as np

__all__ = ["load_ramp", "load_ramp_rate", "task_loads"]


def load_ramp(t, amplitude: float, onset: float, rise: float) -> np.ndarray:
    """amplitude * ramp: 0 before `onset`, linear over `rise`, then constant."""
    return amplitude * np.clip((np.asarray(t, dtype=float) - onset) / rise, 0.0, 1.0)


def load_ramp_rate(t, amplitude: float, onset: float, rise: float) -> np.ndarray:
    """d/dt of load_ramp: amplitude / rise on [onset, onset + rise), else 0."""
    t = np.asarray(t, dtype=float)
    return amplitude * (((t >= onset) & (t < onset + rise)) / rise)


def task_loads(task, t) -> tuple[np.ndarray, np.ndarray]:
    """(tip force N, tip moment N m) of a rack_arm config's `[task]` at times t."""
    return (
        load_ramp(t, task.force_amplitude, task.force_onset, task.force_rise),
        load_ramp(t, task.moment_amplitude, task.moment_onset, task.moment_rise),
    )
