"""The fastest feasible move: the shortest `task.move_duration` (same stroke, same bang-bang
profile, same loads) whose exact inverse stays within the drive's limits,

    max |u(t)| <= margin * motor.supply_voltage   and   max |i(t)| <= motor.current_limit,

over the horizon [0, task.end_time], i = (u - K_b omega)/R the armature current (through
R + L d/dt when L > 0; omega = w_b'/r_1). The maxima are those of the continuous-time inverse:
sampled every s_g/8 (s_g = sqrt(2)/omega_c, the band limit's Gaussian std, the shortest time
scale of the band-limited inverse) and refined by a parabola through the largest sample. The
maxima on the table's own grid are smaller or equal, and unlike them (which depend on where the
samples fall, by up to ~(dt/s_g)^2/8) they fall monotonically as the move gets longer. Shorter moves need more of both (peak acceleration ~ stroke/D^2, peak
speed ~ stroke/D), so feasibility is found by bisection on the duration: the configured duration
(grown by 1.5x up to the horizon if it is infeasible) brackets from above, halving brackets
from below, and the bracket is bisected to `tol_s`. Every step is one exact inverse
(`beam.inverse_dynamics`, the fft line: a fraction of a second each).

The horizon: the move must end before task.end_time, so the longest candidate is
end_time - move_start (less a hair); if even that breaks a limit (e.g. the static tip load
alone needs more current than the drive gives), there is no answer. The shortest candidate is
10 samples of the inverse's grid: below that the table cannot resolve the move.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import beam, config


class Infeasible(ValueError):
    """No duration in the horizon meets the limits, or the request makes no sense."""


@dataclass
class Fastest:
    duration_s: float  # shortest feasible duration found (upper end of the bracket)
    bracket_s: tuple[float, float]  # (infeasible or the floor, feasible)
    cfg: config.Config  # the config with that duration
    peak_voltage_V: float
    peak_current_A: float
    margin: float  # fraction of the supply u may use
    voltage_limit_V: float
    current_limit_A: float
    limited_by: str  # "voltage", "current" or "grid" (the 10-sample floor)
    inversions: int

    def summary(self) -> dict:
        return {
            "duration_s": self.duration_s,
            "bracket_s": list(self.bracket_s),
            "peak_voltage_V": self.peak_voltage_V,
            "peak_current_A": self.peak_current_A,
            "margin": self.margin,
            "voltage_limit_V": self.voltage_limit_V,
            "current_limit_A": self.current_limit_A,
            "limited_by": self.limited_by,
            "inversions": self.inversions,
        }


def with_duration(cfg, duration: float):
    """`cfg` with task.move_duration = duration (validated again)."""
    data = cfg.to_dict()
    data["task"]["move_duration"] = float(duration)
    return config.validate(data, cfg.path)


def _peak(x: np.ndarray) -> float:
    """max |x| of a smooth signal from its samples: the vertex of the parabola through the
    largest one and its neighbours (at least that sample)."""
    k = int(np.argmax(np.abs(x)))
    top = abs(float(x[k]))
    if 0 < k < x.size - 1:
        a, b, c = (float(v) for v in x[k - 1 : k + 2])
        curvature = a - 2.0 * b + c
        if curvature != 0.0:
            top = max(top, abs(b - (c - a) ** 2 / (8.0 * curvature)))
    return top


def peak_grid(cfg) -> np.ndarray:
    """Times on which the peaks are taken: [0, end_time] every min(s_g/8, sample_period)."""
    step = min(math.sqrt(2.0) / beam.band_limit(cfg) / 8.0, cfg.inverse.sample_period)
    return np.arange(int(math.floor(cfg.task.end_time / step)) + 1) * step


def peaks(res: beam.InverseDynamics) -> tuple[float, float]:
    """(max |u| V, max |i| A) of an inverse from its samples (parabola through the largest)."""
    assert res.current is not None
    return _peak(res.u), _peak(res.current)


def fastest_move(cfg, margin: float, *, tol_s: float = 1e-4, progress: Callable[[int], None] | None = None) -> Fastest:
    """Bisection for the shortest feasible move duration (see the module docstring)."""
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0.0 < margin <= 1.0:
        raise Infeasible(f"--margin must be in (0, 1], got {margin!r}")
    if cfg.task.stroke == 0.0:
        raise Infeasible("task.stroke is 0: there is no move whose duration could be shortened")
    v_lim = margin * cfg.motor.supply_voltage
    i_lim = cfg.motor.current_limit
    d_max = (cfg.task.end_time - cfg.task.move_start) * (1.0 - 1e-9)
    d_min = 10.0 * cfg.inverse.sample_period
    if d_min >= d_max:
        raise Infeasible(f"the horizon ({d_max:.4g} s after task.move_start) is shorter than 10 samples")
    seen: dict[float, tuple[float, float]] = {}
    grid = peak_grid(cfg)

    def check(d: float) -> bool:
        if d not in seen:
            seen[d] = peaks(beam.inverse_dynamics(with_duration(cfg, d), t=grid))
            if progress is not None:
                progress(len(seen))
        u, i = seen[d]
        return u <= v_lim and i <= i_lim

    hi = min(cfg.task.move_duration, d_max)  # feasible upper end: grow the configured one
    while not check(hi):
        if hi >= d_max:
            u, i = seen[hi]
            raise Infeasible(
                f"no move duration up to {d_max:.4g} s (the horizon task.end_time - "
                f"task.move_start) keeps |u| <= {v_lim:.4g} V and |i| <= {i_lim:.4g} A: "
                f"at {d_max:.4g} s the inverse needs {u:.4g} V and {i:.4g} A"
            )
        hi = min(1.5 * hi, d_max)
    lo = max(0.5 * hi, d_min)  # infeasible lower end: halve
    while check(lo):
        hi = lo
        if lo == d_min:
            break
        lo = max(0.5 * lo, d_min)
    if hi == d_min:
        limited = "grid"
    else:
        while hi - lo > tol_s:
            mid = 0.5 * (lo + hi)
            if check(mid):
                hi = mid
            else:
                lo = mid
        u_lo, i_lo = seen[lo]  # the limit that the shorter move breaks
        limited = "voltage" if u_lo / v_lim >= i_lo / i_lim else "current"
    u, i = seen[hi]
    return Fastest(
        duration_s=hi,
        bracket_s=(lo, hi),
        cfg=with_duration(cfg, hi),
        peak_voltage_V=u,
        peak_current_A=i,
        margin=float(margin),
        voltage_limit_V=v_lim,
        current_limit_A=i_lim,
        limited_by=limited,
        inversions=len(seen),
    )


def expected_inversions(cfg, tol_s: float = 1e-4) -> int:
    """About how many inversions `fastest_move` makes (a progress total): halvings from the
    horizon to the 10-sample floor, then bisection to tol_s."""
    d = max(cfg.task.end_time - cfg.task.move_start, 1e-9)
    return 2 + int(
        math.ceil(math.log2(max(d / (10 * cfg.inverse.sample_period), 2.0))) + math.log2(max(d / tol_s, 2.0))
    )
