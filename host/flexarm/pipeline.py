"""Collect every table the firmware needs from the host modules (config -> list of codegen.Table).

Sources, in the firmware's table order (all SI):

| table      | source                                                                  |
| ---------- | ----------------------------------------------------------------------- |
| u_ff       | flexarm.beam.inverse_dynamics: armature volts of the exact inverse      |
|            | (plus flexarm.inversion.friction's Coulomb feed-forward: a design with  |
|            | [rig] coulomb_friction > 0)                                             |
| w_b_ref    | flexarm.beam.inverse_dynamics: base displacement of the same inverse    |
| y_ref      | the same inverse's y, y', y'' at r = lambda l on the loop grid, its     |
|            | position column less the correction (see below); from                   |
|            | flexarm.inversion.firmware_references when the two grids differ         |
| correction | flexarm.statics.rack_base_correction                                    |
| model      | flexarm.inversion.firmware_model (fa_model_t fields)                    |
| ident      | flexarm.ident.excitation.multisine: one period of the IDENT excitation  |

The firmware tracks y_d + correction (fa_tables.h). The exact inverse's y already bends under
the tip load, so adding the quasi-static correction on top of it would count the load
deflection twice (3.7e-3 m of tip error, measured by the inversion pre-check). The position
column of y_ref is therefore stored as y_exact - correction: the reference splits into a motion
part and the Bicchi-Melchiorri load correction whose sum is the exact reference. The velocity
and acceleration columns are those of the tracked sum (the firmware adds no derivative of the
correction).
"""

from __future__ import annotations

import numpy as np

from . import beam, codegen, inversion, statics
from .codegen import Table
from .ident import excitation
from .inversion import friction
from .progress import Progress
from .timegrid import time_grid

__all__ = ["collect", "collect_rack", "collect_joint", "joint_refusal"]


def _jsonable(x):
    """Plain JSON types (numpy scalars and arrays become numbers and lists)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def _check_grid(what: str, t, t_loop, dt):
    t = np.asarray(t, dtype=float)
    if t.shape != t_loop.shape or np.max(np.abs(t - t_loop)) > 1e-9 * dt:
        raise codegen.CodegenError(f"{what}: not on the loop grid (0, {dt}, ..., end_time)")


def _model_table(cfg) -> Table:
    """The MODEL table; a lambda the model refuses (lambda >= lambda0) is a CodegenError."""
    try:
        model = inversion.firmware_model(cfg)
    except inversion.UnstableZeroDynamics as exc:
        raise codegen.CodegenError(str(exc)) from None
    return Table(
        "model",
        codegen.pack_model(model)[:, None],
        ("SI",),
        cfg.loop.sample_period,
        0.0,
        "flexarm.inversion.firmware_model",
        "Constants of the firmware model, gains and observer (fa_model_t).",
    )


def collect(cfg) -> list[Table]:
    """Every table of the firmware for config `cfg`, in SI units: the rack arm's set for a
    rack_arm config, the serial arm's joint set for a dh_arm config."""
    if cfg.kind == "dh_arm":
        return collect_joint(cfg)
    if cfg.kind != "rack_arm":
        raise codegen.CodegenError(f"needs a rack_arm or dh_arm config, got kind {cfg.kind!r}")
    return collect_rack(cfg)


def joint_refusal(cfg) -> str | None:
    """Why a dh_arm config cannot give a joint table set (None when it can): no schedule, more
    joints than the firmware streams, or a schedule period outside the firmware's bounds (its
    boot check would refuse the tables). Cheap: checked before any computation."""
    n = len(cfg.joint)
    if "schedule" not in cfg:
        return (
            f"{cfg.path}: no [schedule] with [[waypoint]]s: the joint set-point table samples the schedule "
            "(docs/tables.md#serial-arm-joint-tables)"
        )
    if n > codegen.JOINT_MAX:
        return f"{cfg.path}: {n} joints, the serial-arm firmware streams at most {codegen.JOINT_MAX} (JOINT_SETPOINT)"
    period = float(np.float32(cfg.schedule.sample_period))  # as the table header stores it
    lo, hi = float(np.float32(codegen.PERIOD_MIN_S)), float(np.float32(codegen.PERIOD_MAX_S))
    if not lo <= period <= hi:
        return (
            f"schedule.sample_period: {cfg.schedule.sample_period:g} s, the serial-arm firmware streams one row per "
            f"step at a period in [{codegen.PERIOD_MIN_S:g}, {codegen.PERIOD_MAX_S:g}] s (FA_PERIOD_MIN_S, FA_PERIOD_MAX_S)"
        )
    return None


def collect_joint(cfg) -> list[Table]:
    """The serial arm's tables of a dh_arm config with a [schedule]:

    | table          | rows x cols        | content                                            |
    | -------------- | ------------------ | -------------------------------------------------- |
    | joint_setpoint | samples x joints   | corrected set-points (flexarm.statics.dh_joint_corrections) |
    | joint_nominal  | samples x joints   | the schedule's nominal set-points (interpolated)   |
    | joint_limits   | 1 x joints         | tracking bound per joint ([schedule] tracking_error_max_rad / _m) |

    Units per joint: rad (revolute) or m (prismatic). Time base: row k is the schedule at
    waypoint[0].time + k * sample_period; the firmware's run time starts at START, so it holds
    row 0 until the first waypoint's time and the last row after the last one. Raises
    CodegenError for a config joint_refusal refuses; statics.StuckError names the first sample
    without a solution.
    """
    why = joint_refusal(cfg)
    if why is not None:
        raise codegen.CodegenError(why)
    sc = statics.dh_joint_corrections(cfg)
    period, t0 = float(cfg.schedule.sample_period), float(sc.t[0])
    units = tuple(sc.units)
    s = cfg.schedule
    bound = np.array([[s.tracking_error_max_rad if u == "rad" else s.tracking_error_max_m for u in units]])
    src = "flexarm.statics.dh_joint_corrections"
    dq = sc.q_corrected - sc.q_nominal
    notes = _jsonable(
        {
            "samples": int(sc.t.size),
            "t_end_s": float(sc.t[-1]),
            "V_max": float(sc.V.max()),
            "iterations_max": int(sc.iterations.max()),
            "correction_max_abs": np.abs(dq).max(axis=0),
        }
    )
    return [
        Table(
            "joint_setpoint",
            sc.q_corrected,
            units,
            period,
            t0,
            src,
            "Corrected joint set-points (Bicchi-Melchiorri) along the schedule, streamed to the joint drives.",
            notes,
        ),
        Table(
            "joint_nominal",
            sc.q_nominal,
            units,
            period,
            t0,
            f"{src} (the schedule's nominal set-points)",
            "Nominal (uncorrected) joint set-points along the schedule.",
        ),
        Table(
            "joint_limits",
            bound,
            units,
            period,
            t0,
            "config [schedule] tracking_error_max_rad, tracking_error_max_m",
            "Tracking bound per joint: encoder farther from its set-point faults the run.",
        ),
    ]


def collect_rack(cfg) -> list[Table]:
    """The rack arm's tables of a rack_arm config, in SI units."""
    lam = float(cfg.loop["lambda"])
    dt_inv, dt_loop = cfg.inverse.sample_period, cfg.loop.sample_period
    if np.float32(dt_inv) != np.float32(dt_loop):  # before the slow parts (codegen.check_set)
        raise codegen.CodegenError(
            f"inverse.sample_period = {dt_inv:g} s differs from loop.sample_period = "
            f"{dt_loop:g} s: the firmware streams every table on the loop period"
        )
    t_inv = time_grid(cfg.task.end_time, dt_inv)
    t_loop = time_grid(cfg.task.end_time, dt_loop)
    model = _model_table(cfg)  # first: it refuses lambda >= lambda0 before the slow parts

    with Progress("tables: inverse dynamics (%)", 100) as prog:
        res = beam.inverse_dynamics(
            cfg, lambdas=(lam,), t=t_inv, progress=lambda done, total: prog.step(round(100 * done / total))
        )
    notes = _jsonable(
        {
            "contour": res.contour,
            "error_estimate": res.error_estimate,
            "peak_voltage_V": res.peak_voltage_V,
            "preactuation_start_s": res.preactuation_start_s,
        }
    )
    src = "flexarm.beam.inverse_dynamics"
    tables = [
        Table(
            "u_ff",
            friction.feedforward(cfg, res.t, res.w_b, res.u)[:, None],
            ("V",),
            dt_inv,
            0.0,
            src,
            "Armature-voltage feed-forward u_ff(t) of the inverse dynamics.",
            notes,
        ),
        Table(
            "w_b_ref",
            res.w_b[:, None],
            ("m",),
            dt_inv,
            0.0,
            src,
            "Base-displacement reference w_b(t) of the same inverse.",
        ),
    ]

    # On a common grid the inverse's y at lambda is the reference itself (what
    # firmware_references returns there too, at the cost of a second inversion).
    if dt_inv == dt_loop:
        y, ysrc, ynotes = np.stack(res.outputs[lam], axis=1), f"{src} (y, y', y'' at lambda = {lam})", {}
    else:
        r = inversion.firmware_references(cfg)
        _check_grid("firmware_references", r["t"], t_loop, dt_loop)
        y = np.stack([r["y"], r["yd"], r["ydd"]], axis=1)
        ysrc = f"flexarm.inversion.firmware_references ({r.get('source', '?')})"
        ynotes = _jsonable({k: r[k] for k in ("rms_difference", "lambda") if k in r})

    t_corr, dx_b = statics.rack_base_correction(cfg)
    _check_grid("statics.rack_base_correction", t_corr, t_loop, dt_loop)
    dx_b = np.asarray(dx_b, dtype=float)
    y = y.copy()
    y[:, 0] -= dx_b  # the firmware adds the correction back: y_d + corr = exact y (module doc)
    tables.append(
        Table(
            "y_ref",
            y,
            ("m", "m/s", "m/s^2"),
            dt_loop,
            0.0,
            ysrc,
            "Lambda-output reference on the loop grid: y - correction, y', y''.",
            ynotes,
        )
    )
    tables.append(
        Table(
            "correction",
            dx_b[:, None],
            ("m",),
            dt_loop,
            0.0,
            "flexarm.statics.rack_base_correction",
            "Base set-point correction (Bicchi-Melchiorri), added to y_d in the loop.",
        )
    )
    tables.append(model)
    tables.append(excitation.table(cfg))
    return tables
