"""Arms and problems from configs: dh_arm corrections (one set-point or a schedule) and the rack
arm of a rack_arm config as a one-joint DH chain (the quasi-static base correction)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..loads import task_loads
from ..section import beam_section
from ..timegrid import loop_grid, time_grid
from .arm import PRISMATIC, Arm, Joint
from .recursion import wrench_recursion_batch
from .solvers import OK, STATUS_TEXT, Correction, StuckError, correct, solve_default_batch, weighting_P

__all__ = [
    "solver_options",
    "correct_config",
    "ScheduleCorrection",
    "dh_joint_corrections",
    "rack_arm_as_dh",
    "rack_tip_wrench",
    "rack_base_correction",
]


def solver_options(cfg, method: str | None = None) -> tuple[str, dict]:
    """(method, keyword arguments of correct()) from a dh_arm config's [solver] section."""
    s = cfg.solver
    method = method or s.method
    if method == "bicchi":
        return method, dict(
            tolerance=s.bicchi_tolerance,
            max_iterations=s.bicchi_max_iterations,
            max_step=s.bicchi_max_step,
            length_scale=s.length_scale,
        )
    return method, dict(
        tolerance=s.tolerance, max_iterations=s.max_iterations, length_scale=s.length_scale, secondary=s.secondary
    )


def correct_config(cfg, method: str | None = None, q0=None) -> Correction:
    """Correct the set-points of a dh_arm config (q0 overrides the configured set-points)."""
    arm = Arm.from_config(cfg)
    q0 = np.array([j.setpoint for j in cfg.joint]) if q0 is None else np.asarray(q0, dtype=float)
    method, kw = solver_options(cfg, method)
    P = weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    return correct(arm, q0, np.array(cfg.load.wrench), np.array(cfg.task.wrench), P, method, **kw)


@dataclass
class ScheduleCorrection:
    """Corrected set-points along a schedule: t [s], q_nominal and q_corrected (N, n) in the joint
    units (rad for revolute, m for prismatic joints, see `units`)."""

    t: np.ndarray
    q_nominal: np.ndarray
    q_corrected: np.ndarray
    V: np.ndarray
    iterations: np.ndarray
    units: tuple


def dh_joint_corrections(cfg) -> ScheduleCorrection:
    """Default-method corrections at every sample of the config's [schedule] / [[waypoint]]s.

    Set-points and wrenches are interpolated linearly between waypoints on the schedule's
    sample grid; all samples are solved at once (batched Gauss-Newton). Raises StuckError naming
    the first sample without a solution.
    """
    if "schedule" not in cfg:
        raise ValueError("the config has no [schedule]")
    arm = Arm.from_config(cfg)
    wps = cfg.waypoint
    tw = np.array([w.time for w in wps])
    dt = cfg.schedule.sample_period
    t = time_grid(tw[-1], dt, start=tw[0])

    def interp(key):
        vals = np.array([w[key] for w in wps])
        return np.stack([np.interp(t, tw, vals[:, j]) for j in range(vals.shape[1])], axis=1)

    Qn, WE, WD = interp("setpoint"), interp("wrench"), interp("wrench_desired")
    _, kw = solver_options(cfg, "default")
    P = weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    Q, _E, V, _G, it, status = solve_default_batch(arm, Qn, WE, WD, P, **kw)
    bad = np.nonzero(status != OK)[0]
    if bad.size:
        k = bad[0]
        raise StuckError(
            f"schedule sample t = {t[k]:g} s: {STATUS_TEXT[status[k]]}; V = {V[k]:.3g}", Q[k], float(V[k]), int(it[k])
        )
    units = tuple("rad" if r else "m" for r in arm.revolute)
    return ScheduleCorrection(t=t, q_nominal=Qn, q_corrected=Q, V=V, iterations=it, units=units)


def rack_arm_as_dh(cfg, length: float | None = None, drive: bool = True) -> Arm:
    """The rack arm of a rack_arm config as a DH chain: a prismatic joint along the rack (z_0 is
    the travel), then the beam along x_1, bending in the travel direction (EJ_y = E w t^3/12).

    The joint compliance is the drive's ([drive] compliance, 0 if absent). Out-of-plane
    bending and torsion are taken rigid: the tip load lies in the travel plane.
    """
    sec = beam_section(cfg.beam)
    c = cfg.drive.compliance if (drive and "drive" in cfg) else 0.0
    L = sec.length if length is None else length
    return Arm(
        (
            Joint(
                PRISMATIC,
                a=L,
                alpha=0.0,
                d=0.0,
                theta=0.0,
                compliance=c,
                EA=sec.EA,
                EJy=sec.EI,
                EJz=math.inf,
                GJo=math.inf,
            ),
        )
    )


def rack_tip_wrench(F, M) -> np.ndarray:
    """^E w (N, 6) of a tip force F along the travel and a tip moment M that bends the tip the
    same way as a positive F (so the deflection is F l^3/3EI + M l^2/2EI)."""
    F = np.atleast_1d(np.asarray(F, dtype=float))
    W = np.zeros(F.shape + (6,))
    W[..., 2] = F
    W[..., 4] = -np.asarray(M, dtype=float)
    return W


def rack_base_correction(cfg):
    """Static correction of the lambda-output position reference of a rack_arm config.

    Returns (t [s], dx_b [m]) on the cfg.loop.sample_period grid from 0 to cfg.task.end_time.
    The loop holds the estimated output y^ = x_b(encoder) + w(lambda l) at its reference; the
    tip then sits at that reference + c_d F + w(l) - w(lambda l), where w is the static beam
    deflection under the task's tip force and moment ramps and c_d the drive compliance between
    encoder and carriage. dx_b cancels that: dx_b = -(c_d F + w(l) - w(lambda l)). Under static
    conditions a shift of the reference moves the base by the same amount, so dx_b is the base
    set-point correction. Computed with the recursive compliance model (eq. 11, 19).
    """
    t = loop_grid(cfg)
    F, M = task_loads(cfg.task, t)
    W = rack_tip_wrench(F, M)
    tip = wrench_recursion_batch(rack_arm_as_dh(cfg), np.zeros((t.size, 1)), W).pose[:, 2, 3]
    lam = cfg.loop["lambda"]
    L = cfg.beam.length
    if lam > 0:
        # the wrench at the section lambda l, carried there along the undeformed beam
        Wc = W.copy()
        Wc[:, 3:] += np.cross(np.array([(1.0 - lam) * L, 0.0, 0.0]), W[:, :3])
        out = wrench_recursion_batch(rack_arm_as_dh(cfg, lam * L, drive=False), np.zeros((t.size, 1)), Wc).pose[:, 2, 3]
    else:
        out = np.zeros_like(t)
    return t, -(tip - out)
