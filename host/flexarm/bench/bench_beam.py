"""Benchmark of flexarm.beam: inverse transfer functions per second, pole search, and the full
inverse dynamics (3001 samples, one lambda) with every contour side by side, on the default arm
and on a 0.8 m arm with a 0.12 kg payload (where the old automatic choice was the line).

Per contour: CPU time (process time: the shared machine's load stays out; wall time beside
it), evaluations of the exact model (4x4 boundary problems solved, pole search excluded) and the
largest difference of u, w_b and y (at loop.lambda) to the reference, the line contour at tight
settings (invert_line refined to 1e-12 instead of 1e-8). "tight" Hosono reaches 6 omega_c
instead of 4.5 (its pole crossing and e^-2a bias stay: a = 12 is its best trade-off).

Targets: the fft contour (the default) >= 20x less CPU time than the old default on the
default arm (Hosono), within 1e-8 V on u and 1e-10 m on w_b and y of the tight references of
the old default of each arm (Hosono on the default arm, the line on the 0.8 m arm).
"""

from __future__ import annotations

import time
import tomllib
import warnings
from contextlib import contextmanager
from unittest import mock

import numpy as np

from flexarm import beam, config
from flexarm.paths import DEFAULT_CONFIG

DEFAULT = DEFAULT_CONFIG
SPEEDUP = 20.0
BAR = {"u": 1e-8, "w_b": 1e-10, "y": 1e-10}
ARMS = {"default arm": {}, "0.8 m arm, 0.12 kg": {"beam": {"length": 0.8}, "payload": {"mass": 0.12}}}
# (label, contour, inverse_dynamics options); the first row of each arm is its old default
ROWS = {
    "default arm": [
        ("hosono (old auto)", "hosono", {}),
        ("hosono tight", "hosono", {"hosono_cover": 6.0}),
        ("line", "line", {}),
        ("line tight (ref)", "line", {"line_tol": 1e-12}),
        ("fft (new auto)", "auto", {}),
    ],
    "0.8 m arm, 0.12 kg": [
        ("line (old auto)", "line", {}),
        ("line tight (ref)", "line", {"line_tol": 1e-12}),
        ("fft (new auto)", "auto", {}),
    ],
}
TIGHT_OLD = {"default arm": "hosono tight", "0.8 m arm, 0.12 kg": "line tight (ref)"}


def _cfg(changes: dict, contour: str):
    data = tomllib.loads(DEFAULT.read_text())
    for section, fields in changes.items():
        data[section].update(fields)
    data["inverse"]["contour"] = contour
    return config.validate(data)


@contextmanager
def _count_solves():
    """Count the nodes at which RackArm.inverse_tf solves the boundary problem."""
    count = [0]
    original = beam.RackArm.inverse_tf

    def counted(self, s, *args, **kwargs):
        count[0] += np.asarray(s).size
        return original(self, s, *args, **kwargs)

    with mock.patch.object(beam.RackArm, "inverse_tf", counted):
        yield count


def _run(cfg, **options):
    lam = cfg.loop["lambda"]
    with _count_solves() as count, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        c0, w0 = time.process_time(), time.perf_counter()
        res = beam.inverse_dynamics(cfg, lambdas=(lam,), **options)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return {
        "u": res.u,
        "w_b": res.w_b,
        "y": res.outputs[lam][0],
        "cpu": cpu,
        "wall": wall,
        "nodes": count[0],
        "res": res,
    }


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
    print(f"{'what':<38} {'time s':>8} {'rate':>14}")
    print(f"{'inverse_tf, 2e5 nodes, 1 fraction':<38} {t1 - t0:>8.3f} {s.size / (t1 - t0):>10.3g} /s")
    print(f"{'rhp_poles, box 12000 /s':<38} {t2 - t1:>8.3f} {len(rep.poles):>10d} poles")
    beam.inverse_dynamics(cfg, t=np.linspace(0.0, 1.0, 11))  # imports and caches warm

    ok = True
    for name, changes in ARMS.items():
        print(f"\ninverse_dynamics, {name}, 3001 samples, 1 lambda; max |difference| to line tight")
        print(f"{'contour':<20} {'CPU s':>7} {'wall s':>7} {'model evals':>12} {'u V':>9} {'w_b m':>9} {'y m':>9}")
        runs = {}
        for label, contour, options in ROWS[name]:
            runs[label] = _run(_cfg(changes, contour), **options)
        ref = runs["line tight (ref)"]
        for label, r in runs.items():
            d = {k: float(np.max(np.abs(r[k] - ref[k]))) for k in BAR}
            print(
                f"{label:<20} {r['cpu']:>7.3f} {r['wall']:>7.3f} {r['nodes']:>12d} "
                f"{d['u']:>9.2g} {d['w_b']:>9.2g} {d['y']:>9.2g}"
            )
        new, old, tight = runs["fft (new auto)"], runs[ROWS[name][0][0]], runs[TIGHT_OLD[name]]
        d = {k: float(np.max(np.abs(new[k] - tight[k]))) for k in BAR}
        est = new["res"].error_estimate
        speed = old["cpu"] / new["cpu"]
        meets = all(d[k] <= BAR[k] for k in BAR)
        print(
            f"fft vs {TIGHT_OLD[name]}: u {d['u']:.2g} V, w_b {d['w_b']:.2g} m, y {d['y']:.2g} m "
            f"(bar 1e-8 V, 1e-10 m: {'ok' if meets else 'MISSED'}); fft's own estimate "
            f"{est['fft_bound_V']:.2g} V, {est['fft_bound_m']:.2g} m; CPU {speed:.0f}x less than "
            f"{ROWS[name][0][0]}"
        )
        ok = ok and meets
        if name == "default arm":
            ok = ok and speed >= SPEEDUP
            print(f"target >= {SPEEDUP:g}x on the default arm: {'ok' if speed >= SPEEDUP else 'MISSED'}")
    return 0 if ok else 1
