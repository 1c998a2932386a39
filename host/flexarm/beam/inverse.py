"""Time-domain inverse dynamics of a rack_arm config: u(t), w_b(t) and the lambda-outputs."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import fftline, laplace
from ..timegrid import inverse_grid
from .contour import choose_contour, hosono_terms_for, pole_residues
from .model import RackArm
from .roots import PoleReport
from .task import band_limit, task_delays, task_transforms, tip_move

__all__ = ["InverseDynamics", "inverse_dynamics"]


@dataclass
class InverseDynamics:
    """Result of `inverse_dynamics` (SI). `lambdas[k]` -> (y, y', y'') at r = lambda l."""

    t: np.ndarray  # s
    u: np.ndarray  # V, armature voltage
    w_b: np.ndarray  # m, base (carriage) displacement
    w_tip: np.ndarray  # m, desired tip position, band-limited (what u tracks)
    outputs: dict  # lambda -> (y m, y' m/s, y'' m/s^2), absolute
    contour: dict  # how the Bromwich integral was evaluated
    poles: np.ndarray  # RHP poles of u(s), W_b(s) (1/s), sorted by real part
    residues: np.ndarray  # residue of U(s) (V) at each pole
    peak_voltage_V: float
    preactuation_start_s: float | None  # first time |u| >= threshold before the task starts
    error_estimate: dict
    input: str = "voltage"
    current: np.ndarray | None = None  # A, armature current (u - K_b w_b'/r_1) / (R + L d/dt)

    def summary(self) -> dict:
        """JSON-ready summary (poles as [re, im] pairs)."""
        return {
            "input": self.input,
            "contour": self.contour,
            "poles_per_s": [[float(p.real), float(p.imag)] for p in self.poles],
            "pole_residues_V": [[float(r.real), float(r.imag)] for r in self.residues],
            "peak_voltage_V": self.peak_voltage_V,
            "peak_base_displacement_m": float(np.max(np.abs(self.w_b))),
            "peak_current_A": float(np.max(np.abs(self.current))) if self.current is not None else None,
            "preactuation_start_s": self.preactuation_start_s,
            "error_estimate": self.error_estimate,
            "samples": int(self.t.size),
            "sample_period_s": float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0,
        }


class _Memo:
    """Evaluate the inverse solution once per s array and serve each output from it: the
    inversion routine calls one transform at a time on the same nodes."""

    def __init__(self, arm: RackArm, task, fractions, omega_c: float | None, chunk: int = 40000):
        self.arm, self.task, self.fractions, self.chunk = arm, task, tuple(fractions), chunk
        self.omega_c = omega_c
        self.key = None
        self.value = None

    def _evaluate(self, s):
        """Columns u, w_b, tip, w_at per fraction, armature current (last)."""
        flat = s.reshape(-1)
        n = len(self.fractions)
        arm = self.arm
        out = np.empty((flat.size, 4 + n), dtype=complex)
        for i in range(0, flat.size, self.chunk):
            z = flat[i : i + self.chunk]
            tip, force, moment = task_transforms(self.task, z, self.omega_c)
            with np.errstate(over="ignore", invalid="ignore"):
                sol = self.arm.inverse(z, tip, force, moment, self.fractions)
            out[i : i + self.chunk, 0] = sol.u
            out[i : i + self.chunk, 1] = sol.w_b
            out[i : i + self.chunk, 2] = tip
            out[i : i + self.chunk, 3 : 3 + n] = sol.w_at
            # I = (U - (K_b/r_1) s W_b) / (R + L s): the drive's armature current
            out[i : i + self.chunk, 3 + n] = (sol.u - arm.back_emf_constant / arm.pinion_radius * z * sol.w_b) / (
                arm.resistance + arm.inductance * z
            )
        return out.reshape(s.shape + (4 + n,))

    def get(self, s, column: int, power: int = 0):
        s = np.asarray(s, dtype=complex)
        if self.key is None or self.key.shape != s.shape or not np.array_equal(self.key, s):
            self.key = s.copy()
            self.value = self._evaluate(s)
        assert self.value is not None
        v = self.value[..., column]
        return v * s**power if power else v

    def function(self, column: int, power: int = 0) -> Callable:
        return lambda s: self.get(s, column, power)


@functools.lru_cache(maxsize=32)
def _rhp_poles(arm: RackArm, box: float) -> PoleReport:
    """arm.rhp_poles on the square box, kept per (arm, box): the poles are the arm's, not the
    task's, and loops over tasks (flexarm.fastest, sweeps) would search them again each time."""
    return arm.rhp_poles(box, box)


def _fft_columns(memo: _Memo, jobs, t, task, omega_c: float, s1: float, tol: float):
    """The jobs' (column, power of s) inverses on the fixed line by `fftline.invert_fft`: all
    columns from one evaluation of the exact model per node. The strip is (-s1, s1): s1 is the
    first RHP pole; the first LHP pole is its damped mirror (undamped: exactly -s1), a guess
    that the aliasing estimate checks."""

    def columns(s):
        v = memo._evaluate(s)
        return np.stack([v[..., c] * s**p for c, p in jobs], axis=-1)

    delays = task_delays(task)
    return fftline.invert_fft(columns, t, strip=(-s1, s1), events=(delays[0], delays[-1]), omega_c=omega_c, tol=tol)


def _fft_bound(contour: dict, keys) -> float | None:
    """Sum of the fft line's aliasing, truncation and round-off estimates, max over the outputs
    `keys` (None for the other contours)."""
    est = contour.get("fft_estimates")
    if est is None:
        return None
    return max(sum(est[e][k] for e in ("alias_estimate", "truncation_estimate", "roundoff_estimate")) for k in keys)


def _job_names(lambdas) -> list:
    names = ["u_V", "w_b_m", "w_tip_m"]
    for lam in lambdas:
        names += [f"y@{lam:g}_m", f"y_dot@{lam:g}_m/s", f"y_ddot@{lam:g}_m/s^2"]
    return names + ["i_A"]


def inverse_dynamics(
    cfg,
    lambdas: Sequence[float] = (),
    t=None,
    progress=None,
    *,
    fft_tol: float = 1e-12,
    line_tol: float = 1e-8,
    hosono_cover: float = 4.5,
) -> InverseDynamics:
    """Inverse dynamics of the config's arm and task in the time domain (SI).

    On the grid 0, dt, ..., end_time (dt = cfg.inverse.sample_period) or on `t`: armature
    voltage u, base displacement w_b and the desired tip w_tip, and for each lambda in
    `lambdas` the absolute displacement y, y', y'' at r = lambda l (inverting Y, s Y, s^2 Y of
    the same solution). The task is band-limited by `cfg.inverse.bandwidth` (see `band_limit`).
    The contour follows `cfg.inverse.contour` ("auto" is "fft", see `choose_contour`); Hosono's
    series is lengthened with t so that it covers the band (`hosono_terms_for`).
    `progress(done, total)` is called as the pieces finish. fft_tol, line_tol: relative targets
    of the "fft" and "line" error estimates; hosono_cover: band covered by Hosono's nodes, in
    units of omega_c (raise them for reference runs).
    Stable signature: used by the tables and inversion code.
    """
    arm = RackArm.from_config(cfg)
    task = cfg.task
    t = inverse_grid(cfg) if t is None else np.asarray(t, dtype=float)
    a = cfg.inverse.hosono_a
    wc = band_limit(cfg)
    lambdas = tuple(float(x) for x in lambdas)
    memo = _Memo(arm, task, lambdas, wc)

    tpos = t[t > 0]
    sig_max = a / (tpos.min() if tpos.size else cfg.inverse.sample_period)
    report = _rhp_poles(arm, sig_max)
    poles = report.poles.copy()  # the cached report stays as it is

    def u_of_s(s):
        with np.errstate(over="ignore", invalid="ignore"):
            tip, force, moment = task_transforms(task, s, wc)
            return arm.inverse(s, tip, force, moment).u

    residues = pole_residues(u_of_s, poles)
    contour = choose_contour(cfg, poles, residues)
    contour["poles_counted"] = report.count
    contour["pole_box_per_s"] = [float(x) for x in report.box]

    jobs = [(0, 0), (1, 0), (2, 0)] + [(3 + k, p) for k in range(len(lambdas)) for p in (0, 1, 2)]
    jobs.append((3 + len(lambdas), 0))  # the armature current
    results = np.zeros((len(jobs), t.size))
    done, total = 0, len(jobs)
    try:
        if contour["kind"] == "hosono":
            m = min(20, cfg.inverse.terms // 2)
            pos = np.nonzero(t > 0)[0]
            terms = hosono_terms_for(t[pos], wc, cfg.inverse.terms, cover=hosono_cover)
            groups = sorted(set(terms.tolist()))
            contour["euler_m"] = m
            contour["terms_range"] = [int(terms.min()), int(terms.max())] if terms.size else [0, 0]
            total = len(jobs) * len(groups)
            for n in groups:
                idx = pos[terms == n]
                for j, (col, power) in enumerate(jobs):
                    results[j, idx] = np.real(
                        laplace.invert(memo.function(col, power), t[idx], a=a, l=n - m, m=m, times_per_call=idx.size)
                    )
                    done += 1
                    if progress is not None:
                        progress(done, total)
            if pos.size and pos.size < t.size:  # t = 0: nodes at infinity; hold the limit 0+
                results[:, t <= 0] = results[:, [pos[np.argmin(t[pos])]]]
        elif contour["kind"] == "fft":
            s1 = contour["first_rhp_pole_per_s"] or report.box[1]
            results, fft = _fft_columns(memo, jobs, t, task, wc, s1, fft_tol)
            names = _job_names(lambdas)
            for key in (
                "sigma_per_s",
                "period_s",
                "h_rad_per_s",
                "cutoff_rad_per_s",
                "line_nodes",
                "nodes",
                "fft",
                "strip_per_s",
                "support_s",
                "step_time_s",
            ):
                contour[key] = fft[key]
            contour["fft_estimates"] = {
                key: dict(zip(names, (float(x) for x in fft[key])))
                for key in ("alias_estimate", "truncation_estimate", "roundoff_estimate", "residue_check")
            }
            contour["fft_estimates"]["tolerance"] = fft_tol
            if not fft["tolerance_met"]:
                contour["warning"] = (
                    f"fft line: error estimates above {fft_tol:g} of the signals "
                    f"with {fft['line_nodes']} nodes (see fft_estimates)"
                )
            done = total
            if progress is not None:
                progress(done, total)
        else:
            sigma = contour["sigma_per_s"]
            for j, (col, power) in enumerate(jobs):
                results[j] = np.real(
                    laplace.invert_line(memo.function(col, power), t, sigma, delays=task_delays(task), tol=line_tol)
                )
                done += 1
                if progress is not None:
                    progress(done, total)
    except ValueError as exc:  # flexarm.laplace: transform not finite on the nodes
        raise ValueError(f"inverse.contour = {contour['kind']}: {exc}") from exc

    u, w_b, tip_inv = results[:3]
    current = results[-1]
    outputs = {lam: tuple(results[3 + 3 * k : 6 + 3 * k]) for k, lam in enumerate(lambdas)}
    w_tip = tip_move(task, t, wc)[0]

    peak = float(np.max(np.abs(u))) if u.size else 0.0
    start = min(
        task.move_start,
        task.force_onset if task.force_amplitude else math.inf,
        task.moment_onset if task.moment_amplitude else math.inf,
    )
    threshold = 1e-3 * peak
    early = np.nonzero((np.abs(u) >= threshold) & (t < start))[0] if peak > 0 else np.zeros(0, dtype=int)
    pre = float(t[early[0]]) if len(early) else None
    error = {
        "tip_inversion_max_m": float(np.max(np.abs(tip_inv - w_tip))) if t.size else 0.0,
        "band_limit_tip_max_m": float(np.max(np.abs(w_tip - tip_move(task, t)[0]))) if t.size else 0.0,
        "pole_crossing_bound_V": contour["pole_crossing_bound_V"],
        "hosono_alias_V": math.exp(-2 * a) * peak if contour["kind"] == "hosono" else None,
        "fft_bound_V": _fft_bound(contour, ["u_V"]),
        "fft_bound_m": _fft_bound(contour, ["w_b_m"] + [f"y@{lam:g}_m" for lam in lambdas]),
        "fft_bound_A": _fft_bound(contour, ["i_A"]),
        "preactuation_threshold_V": threshold,
        "u_at_first_sample_V": float(u[0]) if u.size else 0.0,
    }
    return InverseDynamics(
        t=t,
        u=u,
        w_b=w_b,
        w_tip=w_tip,
        outputs=outputs,
        contour=contour,
        poles=poles,
        residues=residues,
        peak_voltage_V=peak,
        preactuation_start_s=pre,
        error_estimate=error,
        input=arm.input,
        current=current,
    )
