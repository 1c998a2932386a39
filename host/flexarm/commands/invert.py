"""`flexarm invert CONFIG [--out DIR] [--figures] [--fastest [--margin M]]`: inverse dynamics of
the rack arm (Sasaki).

Writes DIR/inverse.csv (t, u, w_b, w_tip, then y, y', y'' at r = lambda l of cfg.loop, then the
armature current i), DIR/summary.json (contour, RHP poles, peak voltage and current,
pre-actuation start, error estimate) and DIR/inverse.png. `--fastest` first finds the shortest
task.move_duration whose exact inverse keeps |u| <= M * motor.supply_voltage and the armature
current within motor.current_limit (`flexarm.fastest`, bisection), prints it and writes the
inverse at that duration. `--figures` also recomputes Sasaki & Inooka's Fig. 4-10 from
host/configs/sasaki_*.toml into build/figures/ (one PNG and JSON summary each, and overview.png).
"""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import numpy as np

from .. import beam, config, fastest
from ..outputs import check_target, finite_or_none, first_nonfinite, staged
from ..paths import CONFIGS
from ..progress import Progress

FASTEST_MARGIN = 0.8

# figure number -> (config file, what the paper plots, signal)
FIGURES = {
    4: ("sasaki_fig4_voltage.toml", "input voltage, with payload", "u"),
    5: ("sasaki_fig5_base_motion.toml", "base displacement input", "w_b"),
    6: ("sasaki_fig6_no_load.toml", "input voltage, F = M = 0", "u"),
    7: ("sasaki_fig7_hold_tip.toml", "input voltage, W_s(l) = 0", "u"),
    8: ("sasaki_fig8_no_payload.toml", "input voltage, no payload", "u"),
    9: ("sasaki_fig9_load_at_1s.toml", "input voltage, F and M from t = 1.0 s", "u"),
    10: ("sasaki_fig10_load_at_1_5s.toml", "input voltage, F and M from t = 1.5 s", "u"),
}


def add_parser(sub):
    p = sub.add_parser("invert", help="inverse dynamics: armature voltage and base motion for the task")
    p.add_argument("config", help="rack_arm TOML config")
    p.add_argument("--out", default="build/invert", help="output directory (default build/invert)")
    p.add_argument(
        "--figures", action="store_true", help="also reproduce Sasaki & Inooka's Fig. 4-10 into --figures-dir"
    )
    p.add_argument("--figures-dir", default="build/figures", help="default build/figures")
    p.add_argument(
        "--no-plot", action="store_true", help="leave inverse.png out (batch runs: the plot is most of the time)"
    )
    p.add_argument(
        "--fastest",
        action="store_true",
        help="shortest move duration (same stroke and profile) within the drive's voltage and current "
        "limits; writes the inverse at that duration",
    )
    p.add_argument(
        "--margin",
        type=float,
        default=None,
        help="with --fastest: fraction M in (0, 1] of motor.supply_voltage that u may use "
        f"(default {FASTEST_MARGIN:g}: the rest is the feedback loop's headroom)",
    )
    p.set_defaults(run=run, prepare=prepare)
    return p


def prepare(args):
    """Every check before the work: the config (and each figure config), its kind, the outputs."""
    from ..cli import UserError

    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm",), "invert")
    config.task_rules(cfg.to_dict())
    if args.margin is not None and not args.fastest:
        raise UserError("--margin applies to --fastest only")
    if args.margin is not None and not 0.0 < args.margin <= 1.0:  # also NaN
        raise UserError(f"--margin must be in (0, 1], got {args.margin:g}")
    check_target(args.out, "--out")
    figure_cfgs = {}
    if args.figures:  # validate every figure config before any work or output
        check_target(args.figures_dir, "--figures-dir")
        for number, (name, _, _) in FIGURES.items():
            figure_cfgs[number] = config.load(CONFIGS / name)
    return cfg, figure_cfgs


def _solve(cfg, label: str):
    lam = float(cfg.loop["lambda"]) if "loop" in cfg else None
    lambdas = (lam,) if lam is not None else ()
    with Progress(label, 3 + 3 * len(lambdas)) as prog:

        def step(done, total):  # the total grows with Hosono's term groups
            prog.total = max(int(total), 1)
            prog.step(done)

        try:
            res = beam.inverse_dynamics(cfg, lambdas=lambdas, progress=step)
        except ValueError as exc:  # the transform was not finite on the contour's nodes
            from ..cli import EXIT_STUCK, UserError

            raise UserError(f"{label}: {exc}", EXIT_STUCK) from None
    bad = first_nonfinite(
        {
            "u": res.u,
            "w_b": res.w_b,
            "w_tip": res.w_tip,
            "outputs": list(res.outputs.values()),
            "peak_voltage_V": res.peak_voltage_V,
        }
    )
    if bad is not None:
        from ..cli import EXIT_STUCK, UserError

        raise UserError(f"{label}: the inverse is not finite at {bad} (contour {res.contour['kind']})", EXIT_STUCK)
    return res, lam


def csv_text(res: beam.InverseDynamics, lam) -> str:
    """inverse.csv: header row, SI columns t, u, w_b, w_tip, then y, y', y'' at lambda, then the
    armature current i."""
    cols = {"t": res.t, "u": res.u, "w_b": res.w_b, "w_tip": res.w_tip}
    if lam is not None:
        y, yd, ydd = res.outputs[lam]
        cols.update({"y": y, "y_dot": yd, "y_ddot": ydd})
    if res.current is not None:
        cols["i"] = res.current
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    data = np.column_stack(list(cols.values()))
    for row in data:
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def summary_dict(cfg, res, lam) -> dict:
    # diagnostics may be unbounded (the Hosono pole-crossing bound of an fft run at 10 us): null
    out = finite_or_none(res.summary())
    out["config"] = str(cfg.path) if cfg.path else None
    out["config_hash"] = cfg.hash
    out["lambda"] = lam
    out["units"] = {
        "t": "s",
        "u": "V",
        "w_b": "m",
        "w_tip": "m",
        "y": "m",
        "y_dot": "m/s",
        "y_ddot": "m/s^2",
        "i": "A",
    }
    return out


def _plot_main(path: Path, cfg, res, lam):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    ax = axes[0]
    ax.plot(res.t, res.u, lw=1)
    ax.set_ylabel("armature voltage u [V]")
    ax.set_title(f"inverse dynamics ({res.contour['kind']} contour), peak {res.peak_voltage_V:.3g} V")
    if res.preactuation_start_s is not None:
        ax.axvline(res.preactuation_start_s, color="0.6", ls=":", lw=1)
    ax.grid(alpha=0.3)
    ax = axes[1]
    ax.plot(res.t, 1e3 * res.w_b, label="base w_b")
    ax.plot(res.t, 1e3 * res.w_tip, "--", label="desired tip")
    if lam is not None:
        ax.plot(res.t, 1e3 * res.outputs[lam][0], ":", label=f"y at lambda = {lam:g}")
    ax.set_ylabel("displacement [mm]")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    ax = axes[2]
    ax.semilogy(res.t, np.maximum(np.abs(res.u), 1e-12), lw=1)
    ax.axvline(cfg.task.move_start, color="k", lw=0.8)
    ax.set_ylabel("|u| [V] (pre-actuation)")
    ax.set_xlabel("t [s]")
    ax.set_ylim(1e-9, None)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_figure(path: Path, number: int, title: str, signal: str, res):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    if signal == "u":
        ax.plot(res.t, res.u, lw=1)
        ax.set_ylabel("u [V]")
    else:
        ax.plot(res.t, 1e3 * res.w_b, lw=1)
        ax.set_ylabel("w_b [mm]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"Fig. {number}: {title}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_overview(path: Path, rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5))
    for ax, (number, res) in zip(axes.flat, rows):
        _, title, signal = FIGURES[number]
        if signal == "u":
            ax.plot(res.t, res.u, lw=0.8)
            ax.set_ylabel("u [V]")
        else:
            ax.plot(res.t, 1e3 * res.w_b, lw=0.8)
            ax.set_ylabel("w_b [mm]")
        ax.set_title(f"Fig. {number}: {title}", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(rows) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run(args) -> int:
    from ..cli import EXIT_STUCK, UserError

    cfg, figure_cfgs = prepare(args)
    fast = None
    if args.fastest:
        try:
            fast = _fastest(cfg, FASTEST_MARGIN if args.margin is None else args.margin)
        except fastest.Infeasible as exc:
            raise UserError(str(exc)) from None
        except ValueError as exc:  # the transform was not finite on the contour's nodes
            raise UserError(f"invert --fastest: {exc}", EXIT_STUCK) from None
        cfg = fast.cfg
    res, lam = _solve(cfg, "invert")
    summary = summary_dict(cfg, res, lam)
    if fast is not None:
        summary["fastest"] = {**fast.summary(), "config": args.config}
    with staged(args.out) as stage:
        (stage / "inverse.csv").write_text(csv_text(res, lam))
        (stage / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if not args.no_plot:
            _plot_main(stage / "inverse.png", cfg, res, lam)
    _report(res, args.out, plotted=not args.no_plot)

    if args.figures:
        rows = []
        with staged(args.figures_dir) as stage:
            for number, (_name, title, signal) in FIGURES.items():
                fres, _ = _solve(figure_cfgs[number], f"Fig. {number}")
                _plot_figure(stage / f"fig{number:02d}.png", number, title, signal, fres)
                rows.append((number, fres))
                (stage / f"fig{number:02d}.json").write_text(
                    json.dumps(summary_dict(figure_cfgs[number], fres, None), indent=2) + "\n"
                )
            _plot_overview(stage / "overview.png", rows)
        for number, fres in rows:
            print(
                f"Fig. {number:2d}: peak {fres.peak_voltage_V:7.3f} V, base peak "
                f"{1e3 * np.max(np.abs(fres.w_b)):7.3f} mm, contour {fres.contour['kind']}"
            )
        print(f"figures: {args.figures_dir}/fig04.png .. fig10.png")
    return 0


def _fastest(cfg, margin: float):
    """`--fastest`: the bisection with progress on stderr; prints what it found."""
    if not 0.0 < margin <= 1.0:  # also NaN: checked before any work
        raise fastest.Infeasible(f"--margin must be in (0, 1], got {margin:g}")
    with Progress("fastest: inversions", fastest.expected_inversions(cfg)) as prog:
        fast = fastest.fastest_move(cfg, margin, progress=prog.step)
    why = {
        "voltage": "voltage-limited",
        "current": "current-limited",
        "grid": "limits not reached at 10 samples of the grid",
    }[fast.limited_by]
    print(
        f"fastest move: {fast.duration_s:.4f} s for the {cfg.task.stroke:g} m stroke ({why}; "
        f"{fast.inversions} inversions, bracket {fast.bracket_s[0]:.4f}-{fast.bracket_s[1]:.4f} s)"
    )
    print(
        f"  peak |u| {fast.peak_voltage_V:.4g} V (limit {margin:g} x {cfg.motor.supply_voltage:g} V = "
        f"{fast.voltage_limit_V:.4g} V), peak armature current {fast.peak_current_A:.4g} A "
        f"(limit {fast.current_limit_A:.4g} A)"
    )
    return fast


def _bound(x) -> str:
    """An error bound for the report: 'unbounded' where it overflowed."""
    return f"{x:.2g}" if x is not None and np.isfinite(x) else "unbounded"


def _report(res, out, plotted=True):
    poles = ", ".join(f"{p.real:.4g}{p.imag:+.2g}j" for p in res.poles) or "none"
    c = res.contour
    if c["kind"] == "fft":
        print(
            f"contour: fft (requested {c['requested']}; line sigma = {c['sigma_per_s']:.4g} /s, "
            f"period {c['period_s']:.4g} s, {c['nodes']} evaluations of the model)"
        )
    else:
        sigma = f", sigma = {c['sigma_per_s']:.4g} /s" if "sigma_per_s" in c else ""
        print(f"contour: {c['kind']} (requested {c['requested']}; a = {c['hosono_a']:g}, {c['terms']} terms{sigma})")
    print(f"RHP poles of u(s), W_b(s) [1/s]: {poles}")
    if "warning" in c:
        print(f"warning: {c['warning']}")
    print(
        f"peak voltage {res.peak_voltage_V:.4g} V, peak armature current "
        f"{res.summary()['peak_current_A']:.4g} A; pre-actuation from "
        f"{f'{res.preactuation_start_s:.3f} s' if res.preactuation_start_s is not None else 'none'}"
        f" (|u| >= {res.error_estimate['preactuation_threshold_V']:.2g} V before the task starts)"
    )
    e = res.error_estimate
    if e.get("fft_bound_V") is not None:
        print(
            f"error estimate: tip re-inversion {e['tip_inversion_max_m']:.2g} m, fft line "
            f"(aliasing + truncation + round-off) {e['fft_bound_V']:.2g} V on u, "
            f"{e['fft_bound_m']:.2g} m on w_b and y"
        )
    else:
        print(
            f"error estimate: tip re-inversion {e['tip_inversion_max_m']:.2g} m, "
            f"pole-crossing bound {_bound(e['pole_crossing_bound_V'])} V"
        )
    first = res.error_estimate["u_at_first_sample_V"]
    if abs(first) >= res.error_estimate["preactuation_threshold_V"] > 0:
        print(
            f"warning: u = {first:.3g} V at the first sample: the bounded inverse pre-actuates "
            "before t = 0 and the table misses that part (start the task later)"
        )
    print(f"wrote {out}/inverse.csv, summary.json" + (", inverse.png" if plotted else ""), file=sys.stdout)
