"""`flexarm lambda CONFIG [--json] [--plot]`: lambda0 and the zero dynamics of the config's model.

spring_link: lambda0 = (I2 + m2 lc2^2)/(m2 l2 lc2) and the zero dynamics' eigenvalues at lambda.
rack_arm: lambda0 of the firmware's N-mode model and of N = 1..4 (and the SIL plant's count),
the zero dynamics' eigenvalues at loop.lambda, and the exact beam's first real zero versus lambda.
"""

from __future__ import annotations

import json
from pathlib import Path

from .. import config
from ..outputs import check_target, first_nonfinite, staged


def add_parser(sub):
    p = sub.add_parser("lambda", help="lambda0 and zero dynamics of the lambda-output (De Luca et al.)")
    p.add_argument("config", help="TOML config (kind rack_arm or spring_link)")
    p.add_argument("--lambda", dest="lam", type=float, default=None, help="lambda to report (default: the config's)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--plot", action="store_true", help="write the zero-dynamics locus plot into --out")
    p.add_argument("--out", default="build/lambda", help="output directory of --plot (default build/lambda)")
    p.set_defaults(run=run, prepare=prepare)
    return p


def prepare(args):
    """Every check before the work: the config, its kind, --lambda, the --plot folder."""
    from ..cli import UserError

    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm", "spring_link"), "lambda")
    if args.lam is not None and not 0.0 <= args.lam <= 1.0:
        raise UserError(f"--lambda must be in [0, 1], got {args.lam}")
    if args.plot:
        check_target(args.out, "--out")
    return cfg


def run(args) -> int:
    from ..cli import EXIT_STUCK, UserError
    from ..inversion import plots, report, spring_link

    cfg = prepare(args)
    rep = report.report(cfg, args.lam)
    bad = first_nonfinite(rep)
    if bad is not None:
        raise UserError(f"lambda: the report is not finite at {bad}", EXIT_STUCK)
    if args.plot:
        with staged(args.out) as stage:
            name = "zero_dynamics_locus.png"
            if cfg.kind == "spring_link":
                plots.spring_locus_figure(spring_link.SpringLink.from_config(cfg), Path(stage) / name)
            else:
                plots.rack_locus_figure(cfg, Path(stage) / name)
            (Path(stage) / "lambda.json").write_text(json.dumps(rep, indent=1) + "\n")
        rep["plot"] = str(Path(args.out) / name)
    if args.json:
        print(json.dumps(rep, indent=1))
        return 0
    print(f"model: {rep['model']}")
    print(
        f"lambda = {rep['lambda']:g}, lambda0 = {rep['lambda0']:.4f}: "
        f"zero dynamics {'stable' if rep['stable'] else 'UNSTABLE'}"
    )
    fw = rep.get("lambda0_firmware_basis_by_modes", {})
    for n, l0 in rep.get("lambda0_by_modes", {}).items():
        print(f"  lambda0 with {n} modes: {l0:.4f} (exact loaded modes), {fw[n]:.4f} (bare modes + payload)")
    print(
        "  zero-dynamics eigenvalues (1/s): "
        + ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in rep["zero_dynamics_eigenvalues"])
    )
    if "exact" in rep:
        ex = rep["exact"]
        pairs = [f"{l:.2f}: {z:.4g}" for l, z in zip(ex["lambda"], ex["first_real_zero_per_s"]) if z is not None]
        print("  exact beam, first real zero s (1/s) by lambda: " + ", ".join(pairs[::3]))
        print("  " + ex["note"])
    if args.plot:
        print(f"plot: {rep['plot']}")
    return 0
