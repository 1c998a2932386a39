"""`flexarm correct CONFIG`: joint set-points that cancel the force error of a compliant arm.

For a `dh_arm` config (Bicchi & Melchiorri): the deformed pose and base wrench at the encoder
set-points, and the corrected set-points that make the base wrench the wanted one. With
`--at-deg` the forward model is evaluated at given set-points instead (no solve). For a
`rack_arm` config: the static correction table of the lambda-output reference
(flexarm.statics.rack_base_correction) and its closed-form check.

Exit codes: 0 solved, 2 bad config or arguments, 3 the solver stopped without a solution.
"""

from __future__ import annotations

import json

import numpy as np

from .. import config, statics
from ..cli import EXIT_STUCK, EXIT_USAGE, UserError
from ..outputs import first_nonfinite
from ..section import beam_section

METHODS = ("default", "bicchi")
RENAMED_METHODS = {"seed": "bicchi"}  # old name -> new one (refused naming the new one)


def add_parser(sub):
    p = sub.add_parser("correct", help="correct joint set-points for force errors (Bicchi-Melchiorri)")
    p.add_argument("config", help="TOML config (kind dh_arm, or rack_arm for the correction table)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--at-deg",
        metavar="Q1,Q2,...",
        help="evaluate the model at these set-points (deg; m for prismatic joints), no solve; "
        "write --at-deg=-1,2,3 when the first value is negative",
    )
    p.add_argument(
        "--method",
        metavar="{default,bicchi}",
        help="override [solver] method: default (Gauss-Newton) or bicchi (Bicchi & Melchiorri's steepest descent)",
    )
    p.add_argument(
        "--schedule",
        action="store_true",
        help="dh_arm: corrected set-points at every sample of [schedule] / [[waypoint]]",
    )
    p.set_defaults(run=run, prepare=prepare)
    return p


def parse_setpoints(text: str, arm: statics.Arm) -> np.ndarray:
    """'q1,q2,...' in deg (m for prismatic joints) -> set-points in rad / m."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != arm.n:
        raise UserError(
            f"--at-deg: expected {arm.n} comma-separated values (one per joint), got {len(parts)}", EXIT_USAGE
        )
    try:
        vals = np.array([float(p) for p in parts])
    except ValueError:
        raise UserError(f"--at-deg: not a list of numbers: {text!r}", EXIT_USAGE) from None
    if not np.all(np.isfinite(vals)):
        raise UserError(f"--at-deg: values must be finite: {text!r}", EXIT_USAGE)
    return np.where(arm.revolute, np.radians(vals), vals)


def _deg(arm, q):
    """Set-points for display: deg for revolute, m for prismatic joints."""
    return np.where(arm.revolute, np.degrees(q), q)


def _family_note(arm, c: statics.Correction) -> str:
    rank = arm.n - c.family_dimension
    if c.family_dimension == 0:
        return f"the task fixes {rank} independent wrench components: the solution is locally unique"
    return (
        f"the task fixes only {rank} independent wrench components (rank G = {rank}), so with {arm.n} "
        f"joints the solutions form a {c.family_dimension}-parameter family; this one is "
        f"{c.choice}"
    )


def report(cfg, arm, c: statics.Correction) -> dict:
    """The JSON object of one correction (SI; angles in deg where the key says so)."""

    def point(st, q, e, V, tag):
        return {
            f"tip_pose_{tag}": st.pose.tolist(),
            f"q_setpoint_deg_{tag}": _deg(arm, q).tolist(),
            f"wrench_base_{tag}": st.wrench[0].tolist(),
            f"wrench_error_{tag}": e.tolist(),
            f"V_{tag}": V,
            f"equivalent_joint_rotation_deg_{tag}": _deg(arm, st.equivalent_rotation).tolist(),
            f"joint_torque_{tag}": st.torque.tolist(),
            f"link_deflection_{tag}": st.link_deflection.tolist(),
        }

    out = {
        "config": str(cfg.path),
        "config_hash": cfg.hash,
        "method": c.method,
        "iterations": c.iterations,
        "joint_units": ["deg" if r else "m" for r in arm.revolute],
        "wrench_end_effector": list(cfg.load.wrench),
        "wrench_desired": list(cfg.task.wrench),
    }
    out.update(point(c.initial, c.q_initial, c.e_initial, c.V_initial, "initial"))
    out.update(point(c.final, c.q_final, c.e_final, c.V_final, "final"))
    out["family_dimension"] = c.family_dimension
    out["solution_choice"] = c.choice
    out["note"] = _family_note(arm, c)
    return out


def _fmt(v, digits=4):
    return "[" + "  ".join(f"{x:.{digits}f}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}" for x in v) + "]"


def print_human(out: dict):
    print(f"{out['config']}: method {out['method']}, {out['iterations']} iterations")
    units = out["joint_units"]
    for tag in ("initial", "final"):
        print(f"\n{tag}:")
        print("  tip pose (m):")
        for row in out[f"tip_pose_{tag}"]:
            print("    " + _fmt(row))
        print(f"  set-points ({', '.join(sorted(set(units)))}): {_fmt(out[f'q_setpoint_deg_{tag}'])}")
        print(f"  base wrench (N, N m):    {_fmt(out[f'wrench_base_{tag}'])}")
        print(f"  wrench error (N, N m):   {_fmt(out[f'wrench_error_{tag}'])}")
        print(f"  V = {out[f'V_{tag}']:.3e}")
        print(f"  equivalent joint rotation: {_fmt(out[f'equivalent_joint_rotation_deg_{tag}'])}")
    print(f"\n{out['note']}")


def run_rack(cfg, args) -> int:
    t, dx = statics.rack_base_correction(cfg)
    b = cfg.beam
    EI = beam_section(b).EI
    l, x = b.length, cfg.loop["lambda"] * b.length
    F, M = cfg.task.force_amplitude, cfg.task.moment_amplitude
    cd = cfg.drive.compliance if "drive" in cfg else 0.0
    closed = -(
        cd * F + F * l**3 / (3 * EI) + M * l**2 / (2 * EI) - F * x**2 * (3 * l - x) / (6 * EI) - M * x**2 / (2 * EI)
    )
    out = _finite(
        {
            "config": str(cfg.path),
            "config_hash": cfg.hash,
            "sample_period_s": cfg.loop.sample_period,
            "samples": int(t.size),
            "lambda": cfg.loop["lambda"],
            "drive_compliance_m_per_N": cd,
            "dx_b_final_m": float(dx[-1]),
            "dx_b_closed_form_final_m": closed,
            "t_s": t.tolist(),
            "dx_b_m": dx.tolist(),
        }
    )
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{cfg.path}: static correction of the lambda-output reference (lambda = {cfg.loop['lambda']})")
        print(f"  {t.size} samples at {cfg.loop.sample_period:g} s up to {t[-1]:g} s")
        print(f"  final dx_b = {dx[-1]:.6e} m (closed form {closed:.6e} m), drive compliance {cd:g} m/N")
    return 0


def run_schedule(cfg, args) -> int:
    try:
        sc = statics.dh_joint_corrections(cfg)
    except statics.StuckError as exc:
        raise UserError(f"correct: {exc}", EXIT_STUCK) from None
    arm = statics.Arm.from_config(cfg)
    dq = sc.q_corrected - sc.q_nominal
    _finite({"q_corrected": sc.q_corrected, "V": sc.V})
    if args.json:
        print(
            json.dumps(
                {
                    "config": str(cfg.path),
                    "config_hash": cfg.hash,
                    "t_s": sc.t.tolist(),
                    "joint_units": list(sc.units),
                    "q_nominal": sc.q_nominal.tolist(),
                    "q_corrected": sc.q_corrected.tolist(),
                    "V": sc.V.tolist(),
                    "iterations": sc.iterations.tolist(),
                }
            )
        )
    else:
        k = int(np.argmax(np.abs(dq).max(axis=1)))
        print(
            f"{cfg.path}: {sc.t.size} samples from {sc.t[0]:g} to {sc.t[-1]:g} s, "
            f"at most {int(sc.iterations.max())} iterations, max V {sc.V.max():.2e}"
        )
        print(f"  largest correction at t = {sc.t[k]:g} s (deg / m): {_fmt(_deg(arm, dq[k]))}")
    return 0


def prepare(args):
    """Every check before the work: the config, its kind, the options that go with it."""
    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm", "dh_arm"), "correct")
    if cfg.kind == "rack_arm":
        if args.at_deg is not None or args.method is not None or args.schedule:
            raise UserError("--at-deg, --method and --schedule apply to dh_arm configs only", EXIT_USAGE)
        return cfg, None
    if args.method is not None and args.method not in METHODS:
        if args.method in RENAMED_METHODS:
            raise UserError(
                f"--method {args.method} is now --method {RENAMED_METHODS[args.method]} (renamed after the "
                "method's authors, Bicchi & Melchiorri)",
                EXIT_USAGE,
            )
        raise UserError(f"--method: one of {', '.join(METHODS)}, got {args.method!r}", EXIT_USAGE)
    if args.schedule:
        if "schedule" not in cfg:
            raise UserError(f"--schedule: {cfg.path} has no [schedule] section", EXIT_USAGE)
        if args.at_deg is not None or args.method == "bicchi":
            raise UserError("--schedule uses the default method and no --at-deg", EXIT_USAGE)
    q = parse_setpoints(args.at_deg, statics.Arm.from_config(cfg)) if args.at_deg is not None else None
    return cfg, q


def _finite(out: dict) -> dict:
    bad = first_nonfinite(out)
    if bad is not None:
        raise UserError(f"correct: the result is not finite at {bad}", EXIT_STUCK)
    return out


def run(args) -> int:
    cfg, q = prepare(args)
    if cfg.kind == "rack_arm":
        return run_rack(cfg, args)
    if args.schedule:
        return run_schedule(cfg, args)
    arm = statics.Arm.from_config(cfg)
    P = statics.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    w_E, w_d = np.array(cfg.load.wrench), np.array(cfg.task.wrench)
    if q is not None:
        st = statics.wrench_recursion(arm, q, w_E, jacobian=True)
        e = w_d - st.wrench[0]
        V = float(statics.lyapunov_V(e, P))
        assert st.G is not None
        c = statics.Correction(
            method="at",
            q_initial=q,
            q_final=q,
            initial=st,
            final=st,
            e_initial=e,
            e_final=e,
            V_initial=V,
            V_final=V,
            iterations=0,
            family_dimension=statics.family_dimension(arm, st.G, P, cfg.solver.length_scale),
            choice="the given set-points (--at-deg, no solve)",
        )
    else:
        try:
            c = statics.correct_config(cfg, args.method)
        except statics.StuckError as exc:
            raise UserError(f"correct: {exc}", EXIT_STUCK) from None
    out = _finite(report(cfg, arm, c))
    if args.json:
        print(json.dumps(out))
    else:
        print_human(out)
    return 0
