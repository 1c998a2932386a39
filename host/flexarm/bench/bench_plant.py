"""Benchmark of flexarm.plant: build, discretise and simulate 3000 steps; FE frequency error.

Target: a 3000-step run of the default plant (about 80 states) in under 1 s.
"""

from __future__ import annotations

import time

import numpy as np

from flexarm import config, modes, plant
from flexarm.paths import DEFAULT_CONFIG

DEFAULT = DEFAULT_CONFIG
TARGET_S = 1.0


def _bang_bang(t):
    return np.where((t > 0.5) & (t < 1.0), 3.0, np.where((t >= 1.0) & (t < 1.5), -3.0, 0.0))


def main() -> int:
    cfg = config.load(DEFAULT)
    t = np.arange(3000) * cfg.loop.sample_period
    u = _bang_bang(t)
    exact = modes.clamped_free_modes(cfg, 3).omega
    print(
        f"{'input':<12} {'elements':>8} {'states':>6} {'build s':>8} {'3000 steps s':>12} "
        f"{'f1 err':>9} {'f2 err':>9} {'f3 err':>9}"
    )
    status = 0
    for input in ("voltage", "base_motion"):
        for n in (20, 40, 100):
            t0 = time.perf_counter()
            p = plant.Plant.from_config(cfg, input=input, elements=n)
            t1 = time.perf_counter()
            p.simulate(t, u if input == "voltage" else 0.1 * np.clip((t - 0.5) / 1.0, 0, 1))
            t2 = time.perf_counter()
            ref = exact if input == "base_motion" else modes.rack_natural_frequencies(cfg, 3)
            err = p.natural_frequencies()[:3] / ref - 1
            print(
                f"{input:<12} {n:>8} {p.A.shape[0]:>6} {t1 - t0:>8.3f} {t2 - t1:>12.3f} "
                + " ".join(f"{e:>9.1e}" for e in err)
            )
            if n == cfg.plant.elements and t2 - t0 > TARGET_S:
                status = 1
    st = plant.Plant.from_config(cfg).stepper(cfg.loop.sample_period)
    t0 = time.perf_counter()
    for k in range(3000):
        st.step(u[k])
    dt = time.perf_counter() - t0
    print(f"stepper (SIL node): 3000 steps in {dt:.3f} s ({dt / 3000 * 1e6:.0f} us per step)")
    print(f"target: default plant ({cfg.plant.elements} elements) builds and runs 3000 steps in < {TARGET_S} s")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
