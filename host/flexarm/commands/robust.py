"""`flexarm robust CONFIG`: the design's firmware against the arms its config's [robust] allows.

Monte Carlo over the [robust.vary] distributions of truth fields, then a worst-case search
(corners, Latin hypercube, local refinement of the worst points); every run is the compiled
firmware core in lockstep with the C plant stepper on the design's tables (flexarm.robust).
Dask distributed: a LocalCluster of --workers processes, or --scheduler ADDR. Writes into --out:
campaign.json (settings), samples.csv (as points finish; a run with the same settings and --out
resumes), and at the end robust.json, errors.png, sensitivity.png, worst.png.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path

from .. import config
from ..paths import BUILD

MODES = ("ff", "loop", "both")


def add_parser(sub):
    p = sub.add_parser("robust", help="Monte Carlo and worst-case search of the firmware against uncertain arms")
    p.add_argument("config", help="TOML config (kind rack_arm) with a [robust] table")
    p.add_argument("--samples", type=int, default=None, help="Monte Carlo samples (default: robust.samples)")
    p.add_argument("--modes", default="ff,loop,both", help="law modes, comma-separated (default ff,loop,both)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: the CPUs)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--out", default=str(BUILD / "robust"), help="output folder (default build/robust)")
    p.set_defaults(run=run, prepare=prepare)


def _modes(text: str) -> list[str]:
    from ..cli import UserError

    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if not modes or bad:
        raise UserError(f"robust: --modes: {', '.join(bad) or 'none'}: expected a list of {', '.join(MODES)}")
    if len(set(modes)) != len(modes):
        raise UserError(f"robust: --modes: a mode twice in {text!r}")
    return modes


def _client(args, workers: int):
    """(client, cluster or None). Refuses an unreachable scheduler before anything is written."""
    from ..cli import UserError

    logging.getLogger("distributed").setLevel(logging.ERROR)
    from distributed import Client, LocalCluster

    if args.scheduler:
        try:
            return Client(args.scheduler, timeout="5s", set_as_default=False), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"robust: --scheduler {args.scheduler}: cannot reach it ({type(exc).__name__})") from None
    # BLAS on one thread per worker: the plant's small matrix exponentials are slower threaded
    # on a shared machine, and the workers are the parallelism
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster, set_as_default=False), cluster


def prepare(args):
    """Every check before the work (no cluster started, nothing written): the config, its
    kind and [robust] table with every value rule of [robust.vary], --samples, --modes,
    --workers, --out against a campaign already there, the runner library."""
    from ..cli import UserError
    from ..robust import runner
    from ..robust.campaign import Settings, Store

    cfg = config.load(args.config)
    if cfg.kind != "rack_arm":
        raise UserError(f"robust: {cfg.path}: kind {cfg.kind!r}: a campaign runs a rack_arm config")
    if "robust" not in cfg:
        raise UserError(f"robust: {cfg.path}: no [robust] table (the uncertainty to sample)")
    if float(cfg.task.stroke) == 0.0:  # as for `flexarm sil`: the bound is a fraction of it
        raise UserError(
            "robust: task.stroke = 0: the campaign's bound is sil.tip_rms_bound x |stroke| (a task that moves)"
        )
    if args.samples is not None and args.samples <= 0:
        raise UserError(f"robust: --samples: must be > 0 (got {args.samples})")
    if args.samples is not None and args.samples > config.ROBUST_SAMPLES_MAX:
        raise UserError(f"robust: --samples: at most {config.ROBUST_SAMPLES_MAX} (got {args.samples})")
    modes = _modes(args.modes)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers <= 0:
        raise UserError(f"robust: --workers: must be > 0 (got {workers})")
    settings = Settings.of(cfg, args.samples, modes)  # robust_vary: every value rule (ConfigError)
    if not settings.vary:
        raise UserError(f"robust: {cfg.path}: [robust.vary] is empty (nothing varies)")
    out = Path(args.out)
    store = Store(out, settings)
    problem = store.settings_problem()
    if problem:
        raise UserError(f"robust: {problem}")
    try:
        runner.load_library()
    except runner.RunnerUnavailable as exc:
        raise UserError(f"robust: {exc}") from None
    return cfg, modes, workers, settings, out, store


def run(args) -> int:
    from ..cli import UserError
    from ..commands.tables import generate_or_refuse
    from ..robust import report, runner
    from ..robust.campaign import Campaign, Context, evaluate

    cfg, modes, workers, settings, out, store = prepare(args)
    encs, _ = generate_or_refuse(cfg)  # the design's tables: refused as `flexarm tables` would
    ctx = Context(cfg.to_dict(), str(cfg.path), runner.TableSet(encs), modes, settings.vary)
    try:  # the firmware must start on the design arm itself, in every mode, before any campaign
        evaluate(ctx, "nominal", "nominal", [])
    except runner.NotStarted as exc:
        raise UserError(
            f"robust: the design arm itself: {exc} (`flexarm sil CONFIG --bus lockstep` shows its fault)"
        ) from None
    client, cluster = _client(args, workers)
    try:
        if args.scheduler:
            workers = max(len(client.scheduler_info().get("workers", {})), 1)
        store.open()
        camp = Campaign(settings, ctx, client, store, workers)
        t0 = time.monotonic()
        try:
            camp.run()
        finally:
            store.close()
        wall = time.monotonic() - t0
        data = report.read_samples(store.csv, settings.names, modes)
        summ = report.summary(data, settings.names, settings.bound_m)
        # the worst case of the search mode against the design arm: traces, in this process
        worst = summ[settings.search_mode]["worst"]
        nominal = {m: r for m, r in evaluate(ctx, "nominal", "nominal", [], traces=True)["runs"].items()}
        wrun = nominal
        if worst:
            wu = [float(x) for x in camp._u_of(worst["sample"])]
            wrun = evaluate(ctx, worst["sample"], worst["phase"], wu, traces=True)["runs"]
        rep = {
            "settings": settings.to_json(),
            "engine": {"scheduler": args.scheduler or "LocalCluster", "workers": workers},
            "bound_m": settings.bound_m,
            "nominal": {m: _row(r) for m, r in nominal.items()},
            "modes": summ,
            "search": {
                "mode": settings.search_mode,
                "objective": "RMS tip error / bound, + 1000 for a run that faulted",
                "worst": worst,
            },
            "this_run": {
                "points_run": camp.ran,
                "points_resumed": store.resumed,
                "wall_s": wall,
                "cpu_s": camp.cpu_s,
                "cpu_s_per_point": camp.cpu_s / camp.ran if camp.ran else None,
                "cpu_s_per_run": camp.cpu_s / camp.ran / len(modes) if camp.ran else None,
                "worker_processes_seen": len(camp.pids),
            },
        }
        report.write_json(out / "robust.json", rep)
        report.plot_errors(out / "errors.png", data, settings.bound_m)
        report.plot_sensitivity(out / "sensitivity.png", data, settings.names, settings.bound_m, summ)
        title = "worst case of the search ({}): {}".format(
            settings.search_mode, ", ".join(f"{k} = {v:.3g}" for k, v in (worst or {}).get("values", {}).items())
        )
        report.plot_worst(out / "worst.png", nominal, wrun, title)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    for m in modes:
        s = summ[m]
        print(
            f"robust: {m}: {s['within_bound']}/{s['samples']} within {settings.bound_m:.3g} m "
            f"({100 * (s['fraction_within_bound'] or 0):.1f} %), median RMS {s['rms_tip_error_m'].get('p50', float('nan')):.3g} m, "
            f"worst {s['worst']['rms_tip_error_m']:.3g} m ({s['worst']['sample']}), faults {sum(s['faults'].values())}",
            file=sys.stderr,
        )
    print(f"robust: wrote {out}/robust.json, samples.csv, errors.png, sensitivity.png, worst.png", file=sys.stderr)
    return 0


def _row(r) -> dict:
    return {
        "rms_tip_error_m": r.rms_tip_error_m,
        "max_tip_error_m": r.max_tip_error_m,
        "peak_voltage_V": r.peak_voltage_V,
        "fault": r.fault,
    }
