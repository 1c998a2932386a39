"""Benchmark of flexarm.plant: build, discretise and simulate 3000 steps; FE frequency error; the
C plant stepper (firmware/sil/plant_step.c) per step with the rig's effects off, each, all.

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
    c_stepper(cfg)
    return status


# The rig's effects the C stepper is timed with (docs/rig.md): each alone, then all together.
RIG_CASES = {
    "none": {},
    "friction": {"rig.coulomb_friction": 0.3, "rig.static_friction_ratio": 1.4},
    "compliant drive": {"drive.compliance": 2e-5, "drive.damping": 5.0},
    "backlash": {"drive.compliance": 2e-5, "drive.damping": 5.0, "drive.backlash": 2e-4},
    "sensor errors, latency 2": {"rig.encoder_scale_error": 0.01, "rig.force_offset": 0.02, "rig.latency_steps": 2},
    "current limit 2 A": {"rig.current_limited": True, "motor.current_limit": 2.0},
}
RIG_CASES["all"] = {k: v for case in RIG_CASES.values() for k, v in case.items()}
C_STEPS = 30000
TIE_STEPS = 3000


def c_stepper(cfg) -> None:
    """CPU ns per control step (reading + step) of the C stepper, by its own clock, median of 3 runs."""
    import subprocess
    import tempfile
    from pathlib import Path

    from ..paths import FIRMWARE, FIRMWARE_BUILD
    from ..sil import fast_node
    from ..sil.arm import SilArm

    subprocess.run(
        ["make", "--no-print-directory", "-C", str(FIRMWARE), f"BUILD={FIRMWARE_BUILD}", "plant-node"],
        check=True,
        capture_output=True,
    )
    volts = 3.0 * np.sin(2 * np.pi * 1.3 * np.arange(C_STEPS) * cfg.loop.sample_period)
    volts += np.random.default_rng(5).normal(0, 0.5, C_STEPS)
    print(f"\nC plant stepper, {C_STEPS} steps ({cfg.plant.substeps} sub-steps when nonlinear); its readings")
    print(
        f"and outputs against the Python reference (SilArm) over the first {TIE_STEPS} steps, relative to their scales:"
    )
    print(f"{'effects':<26} {'states':>6} {'systems':>7} {'CPU ns/step':>12} {'max C - Python':>15}")
    with tempfile.TemporaryDirectory() as work:
        for name, fields in RIG_CASES.items():
            d = cfg.to_dict()
            for key, value in fields.items():
                sec, _, f = key.partition(".")
                d.setdefault(sec, {})[f] = value
            arm = SilArm(config.validate(d))
            times: list[float] = []
            for _ in range(3):
                arm.reset()
                fast_node.run_stepper(arm, volts, Path(work), timing=times)
            arm.reset()
            c = fast_node.run_stepper(arm, volts[:TIE_STEPS], Path(work))
            arm.reset()
            ref = []
            for v in volts[:TIE_STEPS]:
                r = arm.sensors()
                arm.step(v)
                ref.append([r["encoder_counts"], r["root_strain"], r["tip_force"], r["tip_moment"], *arm.y])
            ref_a = np.array(ref)
            diff = np.max(np.max(np.abs(c - ref_a), axis=0)[1:] / np.max(np.abs(ref_a), axis=0)[1:])
            st = arm.stepper
            print(f"{name:<26} {st.n:>6} {len(st.modes):>7} {sorted(times)[1]:>12.0f} {diff:>15.1e}")


if __name__ == "__main__":
    raise SystemExit(main())
