"""Benchmark of flexarm.statics: set-point corrections per second on the seed's 5-DOF example with
the default solver (one at a time, and batched as for a schedule table), and the iterations of
the default and the seed solver side by side on both seed examples.

A correction is a full solve from the encoder set-points to V < tolerance (without the report
that `flexarm correct` adds). The loads are the seed's, scaled by a random factor in [0.2, 1]
per problem so no two problems are the same.
Goal: >= 500 corrections/s on one core (met by the batched solver; reported for both).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from flexarm import config, statics

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
GOAL = 500.0
PAPER_ITERATIONS = {3: 335, 5: 1427}


def _problems(cfg, count, seed=7):
    s = np.random.default_rng(seed).uniform(0.2, 1.0, count)
    return s[:, None] * np.array(cfg.load.wrench), s[:, None] * np.array(cfg.task.wrench)


def rate_single(cfg, arm, P, kw, min_time=1.5):
    W_E, W_d = _problems(cfg, 100000)
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    q0 = np.zeros((1, arm.n))
    while time.perf_counter() - t0 < min_time:
        status = statics.solve_default_batch(arm, q0, W_E[n], W_d[n], P, **kw)[-1]
        if status[0] != statics.OK:
            raise RuntimeError("single solve failed")
        n += 1
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0), 0


def rate_batch(cfg, arm, P, kw, size):
    W_E, W_d = _problems(cfg, size)
    t0, c0 = time.perf_counter(), time.process_time()
    Q, E, V, G, it, status = statics.solve_default_batch(arm, np.zeros((size, arm.n)), W_E, W_d, P, **kw)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    if not (status == statics.OK).all():
        raise RuntimeError("batched solve failed on some problems")
    return size / dt, size / dc, int(it.max())


def main() -> int:
    cfg5 = config.load(CONFIGS / "bicchi_5dof.toml")
    arm5 = statics.Arm.from_config(cfg5)
    P = statics.weighting_P(cfg5.solver.force_scale, cfg5.solver.moment_scale)
    _, kw = statics.solver_options(cfg5, "default")

    print("corrections per second, 5-DOF example, default solver (V < "
          f"{cfg5.solver.tolerance:g}), one core")
    print("(per wall-clock second, and per CPU second of this process: the machine is shared)")
    print(f"{'mode':<28} {'per wall s':>11} {'per CPU s':>10} {'max iterations':>15}")
    single, single_cpu, _ = rate_single(cfg5, arm5, P, kw)
    print(f"{'one at a time':<28} {single:>11.0f} {single_cpu:>10.0f} {'':>15}")
    best = single_cpu
    for size in (10, 100, 1000):
        r, rc, it = rate_batch(cfg5, arm5, P, kw, size)
        best = max(best, rc)
        print(f"{f'batched, {size} problems':<28} {r:>11.0f} {rc:>10.0f} {it:>15d}")
    print(f"goal >= {GOAL:g}/s on one core: {'met' if best >= GOAL else 'MISSED'} (best {best:.0f} per CPU s; "
          f"one at a time {'meets' if single_cpu >= GOAL else 'misses'} it)")

    print("\niterations to the stopping rule, from the encoder set-points")
    print(f"{'example':<8} {'default':>8} {'nearest':>8} {'seed':>8} {'paper (seed)':>13} "
          f"{'seed time s':>12}")
    for n in (3, 5):
        cfg = config.load(CONFIGS / f"bicchi_{n}dof.toml")
        d = statics.correct_config(cfg)
        arm = statics.Arm.from_config(cfg)
        Pn = statics.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
        near = statics.solve_default(arm, np.zeros(n), np.array(cfg.load.wrench), np.array(cfg.task.wrench),
                                     Pn, tolerance=cfg.solver.tolerance, max_iterations=500,
                                     secondary="nearest")
        t0 = time.perf_counter()
        s = statics.correct_config(cfg, "seed")
        ts = time.perf_counter() - t0
        print(f"{f'{n}-DOF':<8} {d.iterations:>8d} {near.iterations:>8d} {s.iterations:>8d} "
              f"{PAPER_ITERATIONS[n]:>13d} {ts:>12.2f}")
    print(f"(default and nearest stop at V < {cfg5.solver.tolerance:g}, the seed method at "
          f"V < {cfg5.solver.seed_tolerance:g} with steps of at most "
          f"{np.degrees(cfg5.solver.seed_max_step):g} deg)")
    return 0
