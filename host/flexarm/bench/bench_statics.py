"""Benchmark of flexarm.statics: set-point corrections per second on Bicchi & Melchiorri's 5-DOF example with
the default solver (one at a time, and batched as for a schedule table), and the iterations of
the default and Bicchi & Melchiorri's solver side by side on both of their examples.

A correction is a full solve from the encoder set-points to V < tolerance (without the report
that `flexarm correct` adds; solve_default with it is shown too). One at a time runs
solve_default_one, the scalar single-problem path; the batched solver on one problem is shown
for comparison. The loads are Bicchi & Melchiorri's, scaled by a random factor in [0.2, 1] per
problem so no two problems are the same. Rates are medians of several runs (the machine is shared).
Goal: >= 500 corrections/s on one core, one at a time and batched: met by both.
"""

from __future__ import annotations

import time

import numpy as np

from flexarm import config, statics
from flexarm.paths import CONFIGS

GOAL = 500.0
PAPER_ITERATIONS = {3: 335, 5: 1427}


def _problems(cfg, count, seed=7):
    s = np.random.default_rng(seed).uniform(0.2, 1.0, count)
    return s[:, None] * np.array(cfg.load.wrench), s[:, None] * np.array(cfg.task.wrench)


def _median_rate(solve, count, runs, min_time):
    """Median over `runs` of (solves per wall s, per CPU s), each run at least `min_time` s."""
    walls, cpus, k = [], [], 0
    for _ in range(runs):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < min_time:
            solve(k % count)
            n, k = n + 1, k + 1
        walls.append(n / (time.perf_counter() - t0))
        cpus.append(n / (time.process_time() - c0))
    return float(np.median(walls)), float(np.median(cpus))


def rate_single(cfg, arm, P, kw, how="one", runs=5, min_time=0.4):
    """One problem at a time: how = "one" (solve_default_one), "correct" (solve_default, with the
    report of a Correction) or "batch1" (solve_default_batch on a batch of one)."""
    W_E, W_d = _problems(cfg, 100000)
    q0 = np.zeros(arm.n)

    def solve(k):
        if how == "one":
            status = statics.solve_default_one(arm, q0, W_E[k], W_d[k], P, **kw)[-1]
        elif how == "correct":
            statics.solve_default(arm, q0, W_E[k], W_d[k], P, **kw)  # raises if stuck
            status = statics.OK
        else:
            status = statics.solve_default_batch(arm, q0[None], W_E[k], W_d[k], P, **kw)[-1][0]
        if status != statics.OK:
            raise RuntimeError("single solve failed")

    return _median_rate(solve, W_E.shape[0], runs, min_time)


def rate_batch(cfg, arm, P, kw, size, runs=3):
    W_E, W_d = _problems(cfg, size)
    walls, cpus = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        _Q, _E, _V, _G, it, status = statics.solve_default_batch(arm, np.zeros((size, arm.n)), W_E, W_d, P, **kw)
        walls.append(size / (time.perf_counter() - t0))
        cpus.append(size / (time.process_time() - c0))
        if not (status == statics.OK).all():
            raise RuntimeError("batched solve failed on some problems")
    return float(np.median(walls)), float(np.median(cpus)), int(it.max())


def main() -> int:
    cfg5 = config.load(CONFIGS / "bicchi_5dof.toml")
    arm5 = statics.Arm.from_config(cfg5)
    P = statics.weighting_P(cfg5.solver.force_scale, cfg5.solver.moment_scale)
    _, kw = statics.solver_options(cfg5, "default")

    print(f"corrections per second, 5-DOF example, default solver (V < {cfg5.solver.tolerance:g}), one core")
    print("(per wall-clock second, and per CPU second of this process: the machine is shared;")
    print(" medians of several runs)")
    print(f"{'mode':<36} {'per wall s':>11} {'per CPU s':>10} {'max iterations':>15}")
    its = [
        statics.solve_default_one(arm5, np.zeros(arm5.n), w_E, w_d, P, **kw)[4]
        for w_E, w_d in zip(*_problems(cfg5, 100))
    ]
    single, single_cpu = rate_single(cfg5, arm5, P, kw)
    print(f"{'one at a time (solve_default_one)':<36} {single:>11.0f} {single_cpu:>10.0f} {max(its):>15d}")
    r, rc = rate_single(cfg5, arm5, P, kw, "correct", runs=3, min_time=0.3)
    print(f"{'one at a time, with report':<36} {r:>11.0f} {rc:>10.0f} {'':>15}")
    r, rc = rate_single(cfg5, arm5, P, kw, "batch1", runs=1, min_time=0.5)
    print(f"{'batched solver, 1 problem':<36} {r:>11.0f} {rc:>10.0f} {'':>15}")
    best = 0.0
    for size in (10, 100, 1000):
        r, rc, it = rate_batch(cfg5, arm5, P, kw, size)
        best = max(best, r)
        print(f"{f'batched, {size} problems':<36} {r:>11.0f} {rc:>10.0f} {it:>15d}")
    met = single >= GOAL and best >= GOAL
    print(
        f"goal >= {GOAL:g}/s on one core: {'met' if met else 'MISSED'} (one at a time {single:.0f}, "
        f"batched best {best:.0f} per wall s)"
    )
    print("\niterations to the stopping rule, from the encoder set-points")
    print(f"{'example':<8} {'default':>8} {'nearest':>8} {'bicchi':>8} {'paper':>13} {'bicchi time s':>13}")
    for n in (3, 5):
        cfg = config.load(CONFIGS / f"bicchi_{n}dof.toml")
        d = statics.correct_config(cfg)
        arm = statics.Arm.from_config(cfg)
        Pn = statics.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
        near = statics.solve_default(
            arm,
            np.zeros(n),
            np.array(cfg.load.wrench),
            np.array(cfg.task.wrench),
            Pn,
            tolerance=cfg.solver.tolerance,
            max_iterations=500,
            secondary="nearest",
        )
        t0 = time.perf_counter()
        s = statics.correct_config(cfg, "bicchi")
        ts = time.perf_counter() - t0
        print(
            f"{f'{n}-DOF':<8} {d.iterations:>8d} {near.iterations:>8d} {s.iterations:>8d} "
            f"{PAPER_ITERATIONS[n]:>13d} {ts:>13.2f}"
        )
    print(
        f"(default and nearest stop at V < {cfg5.solver.tolerance:g}, the bicchi method at "
        f"V < {cfg5.solver.bicchi_tolerance:g} with steps of at most "
        f"{np.degrees(cfg5.solver.bicchi_max_step):g} deg)"
    )
    return 0
