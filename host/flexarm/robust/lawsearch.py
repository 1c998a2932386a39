"""The law's settings under the config's uncertainty: a grid over the firmware's loop settings,
each setting's tables made and run on one fixed set of the [robust] Monte Carlo points.

    python -m flexarm.robust.lawsearch [CONFIG] [--samples M] [--workers W] [--out FILE]

For every setting (loop.lambda, pd_natural_frequency, pd_damping_ratio, kalman_force_noise,
kalman_modal_noise; the rest the config's) the design with that setting gives its tables
(commands.tables.generate, as `flexarm tables` would), and the compiled core runs them in mode
`both` against the truth arms of the first M Monte Carlo points of the config's [robust] (the
same points for every setting); feed-forward alone once, for comparison (its volts depend on
the tables' u_ff, which the loop settings leave alone; checked: its result is the same for every
λ tried). Two stages: λ x ω at the config's ζ and noises, then ζ x the carriage force noise x the
modal noise around the best of the first. Per setting: the fraction of the points within the
bound, the median, 95 % and largest RMS tip error, faults. Settings are ranked by the fraction
within the bound, then the 95 % error. Lines on stdout; --out writes the table as JSON.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import config
from ..commands.tables import generate
from ..paths import DEFAULT_CONFIG
from . import runner
from .campaign import Context, evaluate
from .sample import mc_point

STAGE1 = {"lambda": (0.05, 0.1, 0.15, 0.2), "pd_natural_frequency": (20.0, 40.0, 80.0)}
STAGE2 = {
    "pd_damping_ratio": (0.6, 0.8, 1.0),
    "kalman_force_noise": (0.01, 0.05, 0.25),
    "kalman_modal_noise": (0.003, 0.01, 0.03),
}


def _design(cfg, loop: dict):
    d = cfg.to_dict()
    d["loop"].update(loop)
    return config.validate(d, cfg.path)


def _score(res: list[dict], mode: str, bound: float) -> dict:
    rms = np.array([r["runs"][mode]["rms_tip_error_m"] for r in res])
    fault = np.array([r["runs"][mode]["fault"] is not None for r in res])
    ok = (~fault) & (rms <= bound)
    return {
        "within": float(ok.mean()),
        "median_m": float(np.median(rms)),
        "p95_m": float(np.quantile(rms, 0.95)),
        "max_m": float(rms.max()),
        "faults": int(fault.sum()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m flexarm.robust.lawsearch", description=__doc__.split("\n\n")[0])
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG))
    p.add_argument("--samples", type=int, default=100)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.getLogger("distributed").setLevel(logging.ERROR)
    from distributed import Client, LocalCluster

    cfg = config.load(a.config)
    vary = config.robust_vary(cfg)
    bound = float(cfg.sil.tip_rms_bound) * abs(float(cfg.task.stroke))
    seed = int(cfg.robust.seed)
    points = [[float(x) for x in mc_point(seed, i, len(vary))] for i in range(a.samples)]
    cluster = LocalCluster(
        n_workers=a.workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR
    )
    client = Client(cluster)
    rows: list[dict] = []
    t0 = time.monotonic()

    def run(loop: dict, modes: list[str]) -> dict:
        design = _design(cfg, loop)
        encs, _ = generate(design)
        ctx = client.scatter(
            Context(design.to_dict(), str(design.path), runner.TableSet(encs), modes, vary), broadcast=True, hash=False
        )
        futs = [client.submit(evaluate, ctx, f"mc-{i}", "mc", u, pure=False) for i, u in enumerate(points)]
        res = client.gather(futs)
        out = {"loop": loop, **{m: _score(res, m, bound) for m in modes}}
        out["cpu_s"] = sum(r["cpu_s"] for r in res)
        return out

    try:
        base = {k: cfg.loop[k] for k in ("lambda", *STAGE1, *STAGE2) if k != "lambda"} | {"lambda": cfg.loop["lambda"]}
        ref = run(base, ["ff", "both"])
        print(f"{a.samples} points of {a.config}'s [robust] Monte Carlo; bound {bound:.3g} m", flush=True)
        print(f"ff (the tables' feed-forward alone): {_fmt(ref['ff'])}", flush=True)
        print(f"config's law {_law(base)}: both {_fmt(ref['both'])}", flush=True)
        rows.append({**ref, "stage": 0})
        best = (ref["both"]["within"], -ref["both"]["p95_m"]), base
        for stage, grid in ((1, STAGE1), (2, STAGE2)):
            keys = list(grid)
            start = dict(best[1])
            for combo in np.array(np.meshgrid(*[grid[k] for k in keys], indexing="ij")).reshape(len(keys), -1).T:
                loop = {**start, **{k: float(v) for k, v in zip(keys, combo)}}
                if loop == start and stage == 1 and loop == base:
                    continue
                try:
                    r = run(loop, ["both"])
                except config.ConfigError as exc:
                    print(f"stage {stage} {_law(loop)}: refused ({exc})", flush=True)
                    continue
                r["stage"] = stage
                rows.append(r)
                print(f"stage {stage} {_law(loop)}: both {_fmt(r['both'])}", flush=True)
                key = (r["both"]["within"], -r["both"]["p95_m"])
                if key > best[0]:
                    best = key, loop
        print(f"best: {_law(best[1])} ({time.monotonic() - t0:.0f} s)", flush=True)
        if a.out:
            Path(a.out).write_text(json.dumps({"bound_m": bound, "samples": a.samples, "rows": rows}, indent=1) + "\n")
    finally:
        client.close()
        cluster.close()
    return 0


def _law(loop: dict) -> str:
    names = {
        "lambda": "lambda",
        "pd_natural_frequency": "w",
        "pd_damping_ratio": "zeta",
        "kalman_force_noise": "qF",
        "kalman_modal_noise": "qm",
    }
    return ", ".join(f"{names[k]} {loop[k]:g}" for k in names if k in loop)


def _fmt(s: dict) -> str:
    return (
        f"within {100 * s['within']:.1f} %, median {s['median_m']:.3g} m, p95 {s['p95_m']:.3g} m, "
        f"max {s['max_m']:.3g} m, faults {s['faults']}"
    )


if __name__ == "__main__":
    sys.exit(main())
