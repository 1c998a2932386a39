"""`flexarm simulate CONFIG --lambda L [--open-loop|--closed-loop]`: run a lambda-output inversion.

spring_link (model 1): the closed loop (eq. 6-7, PD on y) or an open-loop generator (eq. 2-3 full
order, eq. 5 reduced order) on De Luca's task; RK2 at loop.sample_period or the DOP853 reference.
rack_arm (model 2): closed loop = the firmware's law (Kalman observer of the N-mode model, drive,
saturation, divergence fault) against a loop.plant_modes-mode plant, with the exact reference;
open loop = the reduced-order generator (eq. 5) on the N-mode model driven by that reference,
its feed-forward voltage applied to the same many-mode plant.
Writes simulate.csv, simulate.json and simulate.png into --out (all or nothing).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .. import config
from ..outputs import check_target, first_nonfinite, staged


def add_parser(sub):
    p = sub.add_parser("simulate", help="simulate lambda-output inversion (open or closed loop)")
    p.add_argument("config", help="TOML config (kind rack_arm or spring_link)")
    p.add_argument("--lambda", dest="lam", type=float, default=None, help="output point (default: the config's)")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--closed-loop",
        dest="loop",
        action="store_const",
        const="closed",
        default="closed",
        help="state feedback u* with PD on y (default)",
    )
    g.add_argument("--open-loop", dest="loop", action="store_const", const="open", help="open-loop torque generator")
    p.add_argument(
        "--generator",
        choices=("full", "reduced"),
        default="reduced",
        help="open-loop generator of model 1: full order (eq. 2-3) or reduced order (eq. 5)",
    )
    p.add_argument(
        "--method",
        choices=("rk2", "reference"),
        default="rk2",
        help="model 1 integrator: De Luca's RK2 or a DOP853 reference",
    )
    p.add_argument(
        "--reference",
        choices=("beam", "fft"),
        default="beam",
        help="rack_arm: exact reference from beam.inverse_dynamics (default) or our FFT solution",
    )
    p.add_argument(
        "--plant",
        choices=("modal", "fe"),
        default="modal",
        help="rack_arm closed loop: loop.plant_modes exact modes, or flexarm.plant's FE model",
    )
    p.add_argument(
        "--law",
        choices=("loop", "both"),
        default="loop",
        help="rack_arm closed loop: the firmware's LOOP law or BOTH (u_ff plus PD/by)",
    )
    p.add_argument(
        "--correction",
        action="store_true",
        help="rack_arm closed loop: add statics.rack_base_correction to y_d, as the firmware does",
    )
    p.add_argument(
        "--truth",
        metavar="FILE",
        help="rack_arm: TOML file with a [truth] table, the arm the plant runs (added to the config's own "
        "[truth]; the firmware's model and references stay the design's; docs/rig.md)",
    )
    p.add_argument("--out", default="build/simulate", help="output directory (default build/simulate)")
    p.add_argument(
        "--no-plot", action="store_true", help="leave the .png files out (batch runs: the plots are most of the time)"
    )
    p.set_defaults(run=run, prepare=prepare)
    return p


def _with_lambda(cfg, lam):
    if lam is None:
        return cfg
    d = cfg.to_dict()
    d["loop"]["lambda"] = lam
    return config.validate(d, cfg.path)


def _write_csv(path, columns):
    """One row per step; a run that stopped (diverged) ends at its last finite row."""
    names = list(columns)
    rows = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    rows = rows[: _finite_rows(rows)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow([f"{v:.9g}" for v in r])


def _finite_rows(rows) -> int:
    """Rows before the first one holding a NaN or infinity (a run stopped at a divergence
    bound leaves NaN after its stop)."""
    ok = np.all(np.isfinite(rows), axis=1)
    return rows.shape[0] if ok.all() else int(np.argmin(ok))


def _spring_link(cfg, args, stage):
    from ..cli import UserError
    from ..inversion import deluca, plots, spring_link

    arm = spring_link.SpringLink.from_config(cfg)
    lam0 = spring_link.lambda0(arm)
    if arm.lam >= lam0 and not cfg.loop.allow_unstable:
        raise UserError(
            f"lambda = {arm.lam:g} is not below lambda0 = {lam0:.4f}: the zero dynamics is unstable "
            "(set loop.allow_unstable = true to watch it diverge)"
        )
    mode = "closed" if args.loop == "closed" else args.generator
    arm, run = deluca.run_case(cfg, arm.lam, method=args.method, mode=mode)
    y_lam, y_tip = run.output(arm, arm.lam), run.output(arm, 1.0)
    _write_csv(
        stage / "simulate.csv",
        {
            "t_s": run.t,
            "y_des_rad": run.y_des,
            "y_lambda_rad": y_lam,
            "y_tip_rad": y_tip,
            "d_rad": y_lam - y_tip,
            "u_Nm": run.u,
            "q1_rad": run.q[:, 0],
            "q2_rad": run.q[:, 1],
        },
    )
    if not args.no_plot:
        plots.deluca_figure(
            arm, run, stage / "simulate.png", f"{mode}, {args.method}: lambda = {arm.lam:g}, lambda0 = {lam0:.3g}"
        )

    summary = deluca.key_numbers(cfg, arm, run)
    summary.update(model="spring_link", mode=mode, method=args.method)
    return summary


def _rack(cfg, args, stage, truth):
    from .. import rig
    from ..cli import UserError
    from ..inversion import firmware as fw
    from ..inversion import plots
    from .tables import check_firmware_model

    try:
        fw.check_lambda(cfg)
        check_firmware_model(cfg)  # before the slow references
    except fw.UnstableZeroDynamics as exc:
        raise UserError(str(exc)) from None
    refs = fw.firmware_references(cfg, source=args.reference)
    if args.loop == "closed":
        corr = None
        if args.correction:
            from .. import statics

            corr = statics.rack_base_correction(cfg)[1]
        if args.law == "both" and refs.get("u_ff") is None:  # prepare refuses --reference fft
            raise UserError("--law both needs the feed-forward voltage: use --reference beam")
        res = fw.closed_loop_check(cfg, refs=refs, plant=args.plant, mode=args.law, correction=corr, truth=truth)
    else:
        res = open_loop_rack(cfg, refs, truth)
    t = res["t"]
    _write_csv(
        stage / "simulate.csv",
        {
            "t_s": t,
            "y_des_m": res["y_des"],
            "y_lambda_m": res["y_true"],
            "tip_des_m": res["tip_des"],
            "tip_m": res["tip"],
            "x_b_m": res["x_b"],
            "volts_V": res["volts"],
        },
    )
    if not args.no_plot:
        plots.closed_loop_figure(res, stage / "simulate.png")
        plots.references_figure(refs, stage / "references.png")
    keys = (
        "tip_rms",
        "tip_rms_fraction",
        "y_rms",
        "tip_final_error",
        "peak_volts",
        "fault_at",
        "plant_modes",
        "model_modes",
        "generator_stopped_at",
    )
    summary = {k: res[k] for k in keys if k in res}
    summary.update(
        model="rack_arm",
        mode=args.loop,
        law=args.law if args.loop == "closed" else None,
        correction=bool(args.correction),
        both_mode_max_real_part=fw.both_mode_stability(cfg),
        reference=refs["source"],
        reference_rms_vs_task_profile_m=refs["rms_difference"],
        **{"lambda": float(cfg.loop["lambda"])},
        lambda0=fw.check_lambda(cfg),
        plant=res.get("plant"),
        truth=res["truth"],
        rig_effects=rig.effects(config.truth_config(cfg, truth)).active() if args.plant == "fe" else {},
    )
    return summary


def open_loop_rack(cfg, refs, truth=None):
    """Reduced-order generator (eq. 5) on the N-mode model -> feed-forward volts -> many-mode
    plant (of the arm of the config's [truth] and `truth`; fw.plant_arm)."""
    from ..inversion import firmware as fw
    from ..inversion import rack

    t = refs["t"]
    _q, qd, f = fw.reduced_order_generator(cfg, refs["y"], refs["yd"], refs["ydd"], t)
    m, c = cfg.motor, cfg.carriage
    volts = m.resistance * c.pinion_radius / m.torque_constant * f + m.back_emf_constant / c.pinion_radius * qd[:, 0]
    # the generator stops (NaN after) when unstable zero dynamics (allow_unstable) diverge: the
    # run ends there
    n = _finite_rows(volts[:, None])
    stopped_at = float(t[n]) if n < t.size else None
    if n < 2:
        from ..cli import EXIT_STUCK, UserError

        raise UserError("simulate: the open-loop generator diverged at the first step", EXIT_STUCK)
    whole = t.size
    refs = {k: (v[:n] if isinstance(v, np.ndarray) and v.shape[:1] == (whole,) else v) for k, v in refs.items()}
    t, volts, qd = t[:n], volts[:n], qd[:n]
    volts = np.clip(volts, -m.supply_voltage, m.supply_voltage)
    arm = fw.plant_arm(cfg, truth, plant="modal")
    volts = np.clip(volts, -arm.motor.supply_voltage, arm.motor.supply_voltage)  # the plant's own drive
    plant = rack.rack_arm(arm, cfg.loop.plant_modes)
    A, B, E = plant.state_space(with_drive=True)
    Ad, BEd = fw.zoh(A, np.c_[B, E], t[1] - t[0])
    w = fw.task_loads(cfg, t)
    x = np.zeros(A.shape[0])
    X = np.empty((t.size, x.size))
    for k in range(t.size):
        X[k] = x
        x = Ad @ x + BEd[:, 0] * volts[k] + BEd[:, 1:] @ w[k]
    npl = plant.n
    tip = X[:, :npl] @ plant.point(1.0)
    ylam = X[:, :npl] @ plant.point(cfg.loop["lambda"])
    tip_des = fw.tip_profile(cfg, t)[0]
    stroke = abs(cfg.task.stroke) or 1.0
    err = tip - tip_des
    return dict(
        t=t,
        y_des=refs["y"],
        y_true=ylam,
        tip=tip,
        tip_des=tip_des,
        x_b=X[:, 0],
        volts=volts,
        fault_at=None,
        tip_rms=float(np.sqrt(np.mean(err**2))),
        tip_rms_fraction=float(np.sqrt(np.mean(err**2)) / stroke),
        y_rms=float(np.sqrt(np.mean((ylam - refs["y"]) ** 2))),
        tip_final_error=float(err[-1]),
        peak_volts=float(np.max(np.abs(volts))),
        plant_modes=int(npl - 1),
        model_modes=int(cfg.loop.modes),
        truth=dict(arm.overrides),
        generator_stopped_at=stopped_at,
    )


def prepare(args):
    """Every check before the work: the config, its kind, --lambda, the output folder."""
    from ..cli import UserError

    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm", "spring_link"), "simulate")
    if args.lam is not None and not 0.0 <= args.lam <= 1.0:
        raise UserError(f"--lambda must be in [0, 1], got {args.lam}")
    truth = {}
    if args.truth:
        if cfg.kind != "rack_arm":
            raise UserError("--truth: only rack_arm configs have a plant to run it")
        truth = config.load_truth(args.truth)
    cfg = _with_lambda(cfg, args.lam)
    if cfg.kind == "rack_arm":
        config.task_rules(cfg.to_dict())
        from ..inversion import firmware as fw

        try:  # the arm the plant runs must be one, and one the plant can run
            fw.plant_arm(cfg, truth, "fe" if args.plant == "fe" and args.loop == "closed" else "modal")
        except ValueError as exc:
            if isinstance(exc, config.ConfigError):
                raise
            raise UserError(f"--truth: {exc}") from None
    if cfg.kind == "rack_arm" and args.loop == "closed" and args.law == "both" and args.reference == "fft":
        raise UserError("--law both needs the feed-forward voltage: use --reference beam")
    check_target(args.out, "--out")
    return cfg, truth


def run(args) -> int:
    from ..cli import EXIT_STUCK, UserError

    cfg, truth = prepare(args)
    with staged(args.out) as stage:
        stage = Path(stage)
        summary = _spring_link(cfg, args, stage) if cfg.kind == "spring_link" else _rack(cfg, args, stage, truth)
        bad = first_nonfinite(summary)
        if bad is not None:
            raise UserError(f"simulate: the result is not finite at {bad}", EXIT_STUCK)
        (stage / "simulate.json").write_text(json.dumps(summary, indent=1) + "\n")
    for k, v in summary.items():
        print(f"{k}: {v}")
    print(f"written: {args.out}/simulate.csv, simulate.json" + ("" if args.no_plot else ", simulate.png"))
    return 0
