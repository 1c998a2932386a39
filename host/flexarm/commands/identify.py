"""`flexarm identify LOG [--config DESIGN] --out identified.toml`: the arm's physical parameters
from the log of its IDENT run (docs/identify.md).

LOG is a candump log (a SIL run's frames.log, or a rig's `candump -L`) or a SIL signals.csv.
Writes the identified config (--out), beside it the report (same stem, .json) and the Bode plot
(.png), all or nothing. A log that cannot serve (no IDENT segment, too short for the lowest band,
clipped voltage, dropped frames, another config's tables) is one line naming the problem, exit 2,
nothing written; a fit that stops without converging exits 3.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from .. import config
from ..cli import EXIT_STUCK, UserError
from ..ident import excitation, fit, frf, log, output
from ..ident.identify import MIN_COHERENCE, identify
from ..outputs import check_target, staged
from ..paths import DEFAULT_CONFIG


def add_parser(sub):
    p = sub.add_parser("identify", help="identify the arm's parameters from an IDENT log")
    p.add_argument("log", help="candump log (frames.log) or SIL signals.csv of an IDENT run")
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="the design config the run's tables came from")
    p.add_argument("--out", default="identified.toml", help="identified config (default identified.toml)")
    p.add_argument(
        "--min-coherence",
        type=_coherence,
        default=MIN_COHERENCE,
        help=f"lines below this coherence are left out of the fit (default {MIN_COHERENCE})",
    )
    p.add_argument("--no-plot", action="store_true", help="leave the Bode plot (OUT.png) out")
    p.set_defaults(run=run, prepare=prepare)
    return p


def _coherence(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text}")
    return v


def _fmt(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.6g}"


def print_table(res) -> None:
    f = res.fit
    print(
        f"identify: {res.samples.source}, {res.frf.segments} periods, {res.frf.freq.size} lines "
        f"({f.lines_used['encoder']} encoder, {f.lines_used['strain']} strain kept), "
        f"chi2/dof {f.chi2_per_dof:.3g}, {f.nfev} evaluations, {res.seconds:.1f} s"
    )
    print(f"{'field':<26} {'design':>12} {'identified':>12} {'1 sigma':>10} {'change':>9}")
    for name, (v, s, d) in res.changes.items():
        change = f"{(v / d - 1) * 100:+.2f} %" if d else "-"
        print(f"{name:<26} {_fmt(d):>12} {_fmt(v):>12} {_fmt(s):>10} {change:>9}")
    sm = res.summary
    fd, fi = sm["modal_frequencies_Hz"]["design"], sm["modal_frequencies_Hz"]["identified"]
    print(
        f"modal frequencies (carriage free): design {fd[0]:.4f}, {fd[1]:.4f} Hz; identified {fi[0]:.4f}, {fi[1]:.4f} Hz"
    )
    print(
        f"K_tau/R: design {sm['torque_per_ohm']['design']:.6g}, identified {sm['torque_per_ohm']['identified']:.6g} N m/(A ohm)"
    )
    if res.friction is not None and math.isfinite(res.friction.coulomb_N):
        fr = res.friction
        print(
            f"friction (ramp, {fr.samples} sliding samples): Coulomb {fr.coulomb_N:.4g} +/- {fr.coulomb_sigma_N:.2g} N, "
            f"viscous {fr.damping_Ns_per_m:.5g} +/- {fr.damping_sigma:.2g} N s/m"
            + ("" if fr.breakaway_V is None else f", breakaway {fr.breakaway_V:.4g} V ({fr.breakaway_N:.4g} N)")
        )
    print(f"sensor delay {f.delay_s * 1e3:.3f} +/- {f.delay_sigma_s * 1e3:.2g} ms (nuisance, not written)")
    for b in frf.bands(res.frf):
        if b["excluded"]:
            print(
                f"low coherence: {b['channel']} {b['band_Hz'][0]:g}-{b['band_Hz'][1]:g} Hz: {b['excluded']} of "
                f"{b['lines']} lines left out (coherence down to {b['coherence_min']:.3f})"
            )
    aliased = [d["field"] for d in res.identifiability if d["unexplained"] is not None and d["unexplained"] < 1e-3]
    print("not identifiable apart from the fitted fields (kept at the design): " + ", ".join(aliased))
    for note in sm.get("notes", []):
        print(f"note: {note}")


def prepare(args):
    """Every check before the log is read: the design config, its kind, the log is a regular
    file, --out (a .toml file name in a folder we can write in, none of the three files a
    folder)."""
    cfg = config.load(args.config)
    if cfg.kind != "rack_arm":
        raise UserError(f"identify: {args.config} is a {cfg.kind} config; the IDENT run is the rack arm's")
    if not Path(args.log).is_file():
        raise UserError(f"identify: {args.log}: no such file (the IDENT run's log)")
    out = Path(args.out)
    if out.suffix != ".toml":
        raise UserError(f"identify: --out {out}: the identified config is a .toml file")
    for path in (out, out.with_suffix(".json"), out.with_suffix(".png")):
        if path.is_dir():
            raise UserError(f"identify: --out {out}: {path} is a directory")
    check_target(out.resolve().parent, "--out")
    return cfg, out


def _plot(path: Path, cfg, res, log_name: str) -> None:
    """The Bode plot: the measured FRFs, the fitted model on a fine grid, the residuals."""
    sched = excitation.schedule(cfg)
    fine = np.geomspace(res.frf.freq[0], res.frf.freq[-1], 600)
    values = fit.design_values(cfg)
    values.update(res.fit.values)
    fine_h = fit.model_frf(fit.arm_of(values), fine, sched.dt, res.fit.delay_s)
    title = f"flexarm identify {log_name}: measured and fitted per volt"
    output.plot(path, res.frf, fine, fine_h, res.fit.model, title)


def run(args) -> int:
    cfg, out = prepare(args)
    print(f"identify: {args.log} against {args.config}", file=sys.stderr)
    try:
        res = identify(args.log, cfg, args.min_coherence, source_name=Path(args.log).name)
    except log.LogError as exc:
        raise UserError(f"identify: {exc}") from None
    if res.fit.status <= 0:
        raise UserError(f"identify: the fit stopped without converging ({res.fit.message})", code=EXIT_STUCK)
    with staged(out.resolve().parent) as stage:
        (stage / out.name).write_text(res.text)
        from ..sil.report import write_json

        write_json(stage / (out.stem + ".json"), res.report())
        if not args.no_plot:
            _plot(stage / (out.stem + ".png"), cfg, res, Path(args.log).name)
    print_table(res)
    png = "" if args.no_plot else f", {out.with_suffix('.png').name}"
    print(f"identify: wrote {out}, {out.with_suffix('.json').name}{png}")
    return 0
