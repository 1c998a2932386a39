"""Benchmark of flexarm.beam: inverse transfer functions per second, pole search, and the full
inverse dynamics of the default arm (3001 samples, 400 Hosono terms: 1.2 million nodes).

Target: the default `flexarm invert` solve (inverse_dynamics with one lambda) in under 15 s of
CPU time (process time: the shared machine's load stays out; wall time is printed too).
"""

from __future__ import annotations

import time

import numpy as np

from flexarm import beam, config
from flexarm.paths import DEFAULT_CONFIG

DEFAULT = DEFAULT_CONFIG
TARGET_S = 15.0


def main() -> int:
    cfg = config.load(DEFAULT)
    arm = beam.RackArm.from_config(cfg)
    rng = np.random.default_rng(1)
    s = rng.uniform(1, 100, 200000) + 1j * rng.uniform(-1e4, 1e4, 200000)
    t0 = time.perf_counter()
    arm.inverse_tf(s, fractions=[0.3])
    t1 = time.perf_counter()
    rep = arm.rhp_poles(12000.0, 12000.0)
    t2 = time.perf_counter()
    c2 = time.process_time()
    res = beam.inverse_dynamics(cfg, lambdas=(cfg.loop["lambda"],))
    t3 = time.perf_counter()
    cpu = time.process_time() - c2
    print(f"{'what':<38} {'time s':>8} {'rate':>14}")
    print(f"{'inverse_tf, 2e5 nodes, 1 fraction':<38} {t1 - t0:>8.3f} {s.size / (t1 - t0):>10.3g} /s")
    print(f"{'rhp_poles, box 12000 /s':<38} {t2 - t1:>8.3f} {len(rep.poles):>10d} poles")
    print(f"{'inverse_dynamics, default, 1 lambda':<38} {t3 - t2:>8.3f} {res.t.size:>10d} samples")
    print(f"{'  same, CPU time':<38} {cpu:>8.3f}")
    print(
        f"peak {res.peak_voltage_V:.4g} V, contour {res.contour['kind']}, Hosono terms "
        f"{res.contour.get('terms_range')}, target CPU < {TARGET_S:g} s: "
        f"{'ok' if cpu < TARGET_S else 'MISSED'}"
    )
    return 0 if cpu < TARGET_S else 1
