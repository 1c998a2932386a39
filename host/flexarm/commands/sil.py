"""`flexarm sil [CONFIG]`: firmware + finite-element plant on a (virtual) CAN bus, with checks.

A dh_arm config with a [schedule] runs the serial arm instead (flexarm.sil.serial): the
serial-arm firmware streaming its joint tables to a plant of joint servos and the quasi-static
arm, scenarios corrected, nominal, stop and drop (--scenarios picks some).

Without --scenarios: one run of the task as the options say (mode, lambda, timing). With
--scenarios: named runs of the acceptance list (`main` = both, ff, loop; `all` = every one) on
one bus; in a VM all of them share one boot. `--bus lockstep`: in this process instead, the
firmware core's shared library on the config's tables (flexarm.sil.inprocess; the serial arm's
controller for a dh_arm), what needs a bus refused by name. Writes OUT/report.json (and one
folder per run) and exits 0 only when every check of every run holds.
"""

from __future__ import annotations

from pathlib import Path

from .. import config
from ..cli import UserError
from ..outputs import check_target
from ..paths import DEFAULT_CONFIG


def add_parser(sub):
    p = sub.add_parser("sil", help="software in the loop: firmware + plant on vcan, report and checks")
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="TOML config (default: the default arm)")
    p.add_argument(
        "--bus",
        metavar="IFACE",
        help="CAN interface to use (default: vcan0/can0 if up, else a VM); lockstep: no bus, the scenarios "
        "in this process (the firmware core's shared library, no firmware build; docs/sil.md)",
    )
    p.add_argument(
        "--mode", choices=("ff", "loop", "both", "ident"), help="law mode, or the IDENT run (default: [sil] mode)"
    )
    p.add_argument("--lambda", dest="lam", type=float, metavar="L", help="lambda-output point (default: loop.lambda)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument(
        "--lockstep",
        dest="timing",
        action="store_const",
        const="lockstep",
        help="plant sends SYNC and waits for each command (default)",
    )
    timing.add_argument(
        "--realtime", dest="timing", action="store_const", const="realtime", help="plant and firmware on the wall clock"
    )
    p.add_argument("--duration", type=float, metavar="S", help="run only the first S seconds of the task")
    p.add_argument(
        "--scenarios", metavar="LIST", help="comma-separated runs of the acceptance list, or main (both,ff,loop) or all"
    )
    p.add_argument("--firmware", metavar="PATH", help="firmware binary (default: build/firmware/flexarm-linux)")
    p.add_argument(
        "--plant-node",
        choices=("auto", "c", "python"),
        default="auto",
        help="plant node of the lockstep runs: the C node (build/firmware/flexarm-plant-node, "
        "fast; garbage and real-time runs stay on Python) or the Python reference "
        "(default auto: C when built)",
    )
    p.add_argument(
        "--truth",
        metavar="FILE",
        help="TOML file with a [truth] table: the arm the plant runs, added to the config's own [truth] "
        "(the tables and the firmware stay the design's; docs/rig.md)",
    )
    p.add_argument("--out", default="build/sil", help="output directory (default: build/sil)")
    p.add_argument(
        "--no-plot",
        action="store_true",
        help="leave the plot.png files out (batch runs: the plots are most of the time)",
    )
    p.set_defaults(run=run, prepare=prepare)
    return p


def prepare_serial(cfg, args) -> list[str]:
    """A dh_arm config: the serial arm's checks (flexarm.sil.serial) and its scenario list."""
    from ..sil import serial

    if args.truth:
        raise UserError("--truth: the serial arm's SIL runs its design (a truth is for rack_arm configs)")
    why = serial.refusal(cfg)
    if why is not None:
        raise UserError(f"sil: {why}")
    if args.mode or args.lam is not None or args.timing == "realtime" or args.duration is not None or args.firmware:
        raise UserError(
            "sil: a dh_arm config runs the serial arm's lockstep scenarios: leave out --mode, --lambda, "
            "--realtime, --duration and --firmware"
        )
    names = list(serial.SCENARIOS)
    if args.scenarios and args.scenarios not in ("all", "main"):
        names = [n.strip() for n in args.scenarios.split(",")]
        bad = [n for n in names if n not in serial.SCENARIOS]
        if bad:
            raise UserError(
                f"--scenarios: unknown serial-arm scenario {bad[0]!r} (have: {', '.join(serial.SCENARIOS)})"
            )
    check_target(args.out, "--out")
    return names


def check_sil_bounds(cfg, s: dict, unstable: bool = True) -> None:
    """The [sil] rules that depend on the task (config.sil_rules) and, with `unstable`, the
    unstable scenario's lambda above lambda0 of the firmware's model: below it there is no
    divergence to check. `flexarm check` applies them to a config's [sil] section."""
    config.sil_rules(cfg.to_dict(), s)
    if not unstable:
        return
    from ..inversion import firmware as fw
    from ..inversion import rack

    lam0 = rack.lambda0(rack.rack_arm(cfg, payload=fw.LAMBDA0_PAYLOAD))
    if not s["unstable_lambda"] > lam0:
        raise config.ConfigError(
            "sil.unstable_lambda",
            f"must be above lambda0 = {lam0:.4f} of the "
            f"{cfg.loop.modes}-mode model, got {config.fmt(s['unstable_lambda'])}",
        )


def prepare(args):
    """Every check before any build or run: the config, its kind, the truth, the [sil] bounds
    (on the section's defaults too), the scenario list and options, the output folder.
    Returns (config, run names, custom run or None, the truth's overrides)."""
    from ..sil import harness, inprocess, runner

    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm", "dh_arm"), "sil")
    if cfg.kind == "dh_arm":
        if args.bus == inprocess.BUS:
            from ..sil import lockstep

            if not lockstep.LOCKSTEP_LIB.is_file():
                raise UserError(f"--bus {inprocess.BUS}: {lockstep.LOCKSTEP_LIB} not built (make -C firmware lib)")
        return cfg, prepare_serial(cfg, args), None, {}
    config.task_rules(cfg.to_dict())
    import numpy as np

    if np.float32(cfg.inverse.sample_period) != np.float32(cfg.loop.sample_period):  # as `flexarm tables`
        raise config.ConfigError(
            "inverse.sample_period",
            f"must equal loop.sample_period = {config.fmt(cfg.loop.sample_period)} s (the firmware streams "
            f"every table on the loop period), got {config.fmt(cfg.inverse.sample_period)}",
        )
    truth = config.load_truth(args.truth) if args.truth else {}
    arm = config.truth_config(cfg, truth)  # the arm the plant runs must be a valid arm
    from .. import rig

    if rig.effects(arm).friction:  # ... and one the plant can step (before a VM boots): the one
        # refusal of the plant's set-up is the friction scheme's (plant.substeps); building the
        # plant costs about a second, so it is built here only when that refusal can happen
        from ..sil.arm import SilArm

        SilArm(arm)
    s = harness.sil_settings(cfg)
    check_target(args.out, "--out")
    known = list(harness.scenarios(cfg))
    custom = None
    names: list[str] = []
    if args.scenarios:
        if args.mode or args.lam is not None or args.timing:
            raise UserError(
                "--scenarios fixes mode, lambda and timing per run: leave out --mode/--lambda/--lockstep/--realtime"
            )
        for item in args.scenarios.split(","):
            item = item.strip()
            if item == "all":
                names += known
            elif item == "main":
                names += list(harness.MAIN_SCENARIOS)
            elif item.partition("@")[0] in known:  # NAME@c / NAME@python: on that plant node
                if item.partition("@")[2] not in ("", *runner.PLANT_NODES):
                    raise UserError(
                        f"--scenarios: {item!r}: the plant node after @ is one of {', '.join(runner.PLANT_NODES)}"
                    )
                names.append(item)
            else:
                raise UserError(
                    f"--scenarios: unknown run {item!r} (have: main, all, {', '.join(known)}; NAME@c, NAME@python)"
                )
        names = list(dict.fromkeys(names))
        # drop, garbage and late are judged against the clean run of the same law: run it first
        clean = s["mode"]
        if any(n.partition("@")[0] in ("drop", "garbage", "late") for n in names) and clean not in names:
            names.insert(0, clean)
        # mismatch is judged against feed-forward alone on the same arm: run that just before it
        at = next((i for i, n in enumerate(names) if n.partition("@")[0] == "mismatch"), None)
        if at is not None and not any(n.partition("@")[0] == "mismatch-ff" for n in names[:at]):
            names = [n for n in names if n.partition("@")[0] != "mismatch-ff"]
            at = next(i for i, n in enumerate(names) if n.partition("@")[0] == "mismatch")
            names.insert(at, "mismatch-ff")
        if args.bus == inprocess.BUS:  # the runs that need a bus are refused by name, left out of all
            asked = [n.strip() for n in args.scenarios.split(",")]
            for n in names:
                why = inprocess.refusal(n)
                if why is not None and n in asked:
                    raise UserError(why)
            left = [n for n in names if inprocess.refusal(n) is not None]
            names = [n for n in names if n not in left]
            if left:
                print(f"sil: --bus {inprocess.BUS}: left out {', '.join(left)} (they need a CAN bus)")
    else:
        if args.lam is not None and not 0.0 <= args.lam <= 1.0:
            raise UserError(f"--lambda: must be in [0, 1], got {args.lam}")
        custom = {"mode": args.mode or s["mode"], "timing": args.timing or s["timing"], "lam": args.lam}
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be > 0, got {args.duration}")
    if args.bus == inprocess.BUS:
        if custom is not None and custom["timing"] == "realtime":
            raise UserError(f"--bus {inprocess.BUS}: runs in lockstep only (--realtime, or sil.timing = realtime)")
        if args.firmware:
            raise UserError(f"--bus {inprocess.BUS}: runs the core's shared library (leave out --firmware)")
        if args.plant_node == "c":
            raise UserError(f"--bus {inprocess.BUS}: runs the Python reference plant (leave out --plant-node c)")
        from ..sil import lockstep

        if not lockstep.LOCKSTEP_LIB.is_file():
            raise UserError(f"--bus {inprocess.BUS}: {lockstep.LOCKSTEP_LIB} not built (make -C firmware lib)")
    if args.firmware and not Path(args.firmware).is_file():
        raise UserError(f"--firmware: no such file {args.firmware}")
    check_sil_bounds(cfg, s, unstable=custom is None and any(n.partition("@")[0] == "unstable" for n in names))
    return cfg, names, custom, dict(arm.overrides)


def run(args) -> int:
    from ..sil import runner

    cfg, names, custom, truth = prepare(args)
    if cfg.kind == "rack_arm":  # the firmware's model first (50 ms), as `flexarm tables`: its
        # refusals name the field (exit 2) before any build, VM or run
        from ..inversion import UnstableZeroDynamics
        from .tables import check_firmware_model

        try:
            check_firmware_model(cfg)
        except UnstableZeroDynamics as exc:
            raise UserError(f"sil: tables: {exc}") from None
    if args.bus == "lockstep":
        return _run_lockstep(cfg, names, custom, truth, args)
    if cfg.kind == "dh_arm":
        from ..sil import serial

        try:
            return serial.run(Path(args.config), names, Path(args.out), bus=args.bus)
        except (ValueError, RuntimeError, FileNotFoundError) as exc:
            raise UserError(str(exc), code=1) from None
    try:
        return runner.run(
            Path(args.config),
            names,
            Path(args.out),
            bus=args.bus,
            custom=custom,
            firmware=Path(args.firmware).resolve() if args.firmware else None,
            duration=args.duration,
            plant_node=args.plant_node,
            truth=truth,
            plot=not args.no_plot,
        )
    except config.ConfigError:
        raise
    except (ValueError, RuntimeError, FileNotFoundError) as exc:
        raise UserError(str(exc), code=1) from None


def _run_lockstep(cfg, names, custom, truth, args) -> int:
    """--bus lockstep: every run in this process, staged (nothing written unless all of it is)."""
    from .. import codegen
    from ..inversion import UnstableZeroDynamics
    from ..outputs import staged
    from ..sil import inprocess, runner

    try:
        with staged(args.out) as stage:
            if cfg.kind == "dh_arm":  # the serial arm's runs have no plots
                from ..sil import serial

                rc = serial.execute_in_process(cfg, names, stage)
            else:
                rc = inprocess.execute(cfg, names, stage, custom=custom, duration=args.duration, truth=truth)
                runner.finish(stage, plot=not args.no_plot)
    except config.ConfigError:
        raise
    except codegen.F32RangeError as exc:  # the config's tables: as `flexarm tables`
        from .tables import f32_refusal

        raise UserError(f"sil: tables: {f32_refusal(cfg, exc)}") from None
    except (codegen.CodegenError, UnstableZeroDynamics) as exc:  # the config's tables: as `flexarm tables`
        raise UserError(f"sil: tables: {exc}") from None
    except (ValueError, RuntimeError) as exc:
        raise UserError(str(exc), code=1) from None
    return rc
