"""Benchmark of flexarm robust: runs of the default 3-s task per minute, per core and in all, on
Dask LocalClusters of 1 and 2 worker processes.

A *run* is one truth arm in one mode (the compiled firmware core against the C plant, 3000
control steps, the plant's plan built for it); a *point* is one truth arm in the three modes
(one plan, three runs), what a campaign's task does. The points are the default config's
[robust] Monte Carlo samples (friction on in nearly all of them: 4 sub-steps per step).

Target: >= 500 runs of the default task per minute per core. The machine may be shared and
loaded, so the rate per core is taken from the CPU time the workers spent on the points (their
processes' CPU clocks), and the wall times and the speed-up from 1 to 2 workers are printed
beside it.
"""

from __future__ import annotations

import logging
import os
import time

from flexarm import config
from flexarm.commands.tables import generate
from flexarm.paths import DEFAULT_CONFIG
from flexarm.robust import runner
from flexarm.robust.campaign import Context, evaluate
from flexarm.robust.sample import mc_point

TARGET_RUNS_PER_MIN_PER_CORE = 500.0
POINTS = 60
MODES = ["ff", "loop", "both"]


def _process_cpu() -> float:
    return time.process_time()


def _campaign(client, fut, vary, seed: int, points: int, offset: int) -> tuple[float, float, float]:
    """Wall seconds, the tasks' CPU seconds (summed) and the worker processes' whole CPU seconds
    (tasks, Dask's own threads and the gaps between tasks) of `points` points, all submitted at
    once."""
    before = client.run(_process_cpu)
    t0 = time.monotonic()
    futs = [
        client.submit(evaluate, fut, f"mc-{i}", "mc", list(mc_point(seed, i, len(vary))), pure=False)
        for i in range(offset, offset + points)
    ]
    res = client.gather(futs)
    wall = time.monotonic() - t0
    after = client.run(_process_cpu)
    whole = sum(after[k] - before[k] for k in after if k in before)
    return wall, sum(r["cpu_s"] for r in res), whole


def main() -> int:
    from distributed import Client, LocalCluster

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.getLogger("distributed").setLevel(logging.ERROR)
    import subprocess

    from flexarm.paths import FIRMWARE, FIRMWARE_BUILD

    subprocess.run(
        ["make", "--no-print-directory", "-C", str(FIRMWARE), f"BUILD={FIRMWARE_BUILD}", "robust-lib"],
        check=True,
        capture_output=True,
    )
    cfg = config.load(DEFAULT_CONFIG)
    vary = config.robust_vary(cfg)
    encs, _ = generate(cfg)
    ctx = Context(cfg.to_dict(), str(cfg.path), runner.TableSet(encs), MODES, vary)
    seed = int(cfg.robust.seed)
    print(f"{POINTS} points of the default [robust] Monte Carlo, {len(MODES)} modes each ({POINTS * len(MODES)} runs)")
    print(
        f"{'workers':>7} {'wall s':>8} {'task CPU s':>10} {'worker CPU s':>12} {'CPU ms/run':>10} {'CPU ms/point':>12} "
        f"{'runs/min/core (CPU)':>20} {'runs/min (wall)':>16} {'points/min (wall)':>18}"
    )
    walls = {}
    rates = {}
    for w in (1, 2):
        cluster = LocalCluster(
            n_workers=w,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        try:
            fut = client.scatter(ctx, broadcast=True, hash=False)
            _campaign(client, fut, vary, seed, 2 * w, 10_000)  # warm-up: imports, tables, library
            wall, task_cpu, whole = _campaign(client, fut, vary, seed, POINTS, 0)
        finally:
            client.close()
            cluster.close()
        runs = POINTS * len(MODES)
        walls[w] = wall
        cpu = max(task_cpu, whole)  # the workers' whole CPU time when it is more: Dask's share counted
        rates[w] = 60.0 * runs / cpu
        print(
            f"{w:>7} {wall:>8.2f} {task_cpu:>10.2f} {whole:>12.2f} {1e3 * cpu / runs:>10.1f} {1e3 * cpu / POINTS:>12.1f} "
            f"{rates[w]:>20.0f} {60.0 * runs / wall:>16.0f} {60.0 * POINTS / wall:>18.0f}"
        )
    print(f"speed-up from 1 to 2 workers (wall): {walls[1] / walls[2]:.2f}x (CPUs on this host: {os.cpu_count()})")
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    ok = min(rates.values()) >= TARGET_RUNS_PER_MIN_PER_CORE
    print(
        f"target: >= {TARGET_RUNS_PER_MIN_PER_CORE:.0f} runs of the default task per minute per core (CPU time): "
        f"{'met' if ok else 'NOT met'} ({min(rates.values()):.0f})"
    )
    return 0 if ok else 1
