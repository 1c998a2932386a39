"""De Luca, Lucibello & Ulivi's simulations (Fig. 4-8) and their key numbers.

    python -m flexarm.inversion.deluca [OUT_DIR]      (default build/figures)

writes deluca_fig4.png .. deluca_fig8.png (closed loop, RK2 at 1 ms), deluca_unstable.png (a lambda
above lambda0: the torque explodes within the move), deluca_zero_dynamics.png, and prints the
numbers the tests assert.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .. import config
from ..paths import CONFIGS
from . import spring_link

__all__ = ["FIGURES", "run_case", "key_numbers", "write_figures", "main"]

# figure -> (config file, lambda)
FIGURES = {
    "fig4": ("deluca_uniform.toml", 0.0),
    "fig5": ("deluca_uniform.toml", 0.3),
    "fig6": ("deluca_uniform.toml", 0.6),
    "fig7": ("deluca_lambda0_1p5.toml", 1.0),
    "fig8": ("deluca_lambda0_1p5.toml", 0.6),
    "unstable": ("deluca_uniform.toml", 1.0),
}


def run_case(cfg, lam, method="rk2", mode="closed"):
    """Closed-loop (or generator) run of model 1 at lam with the config's task and PD poles."""
    arm = spring_link.SpringLink.from_config(cfg, lam)
    kp, kd = spring_link.pd_gains(cfg.loop.pd_natural_frequency, cfg.loop.pd_damping_ratio)
    return arm, spring_link.simulate(
        arm,
        spring_link.task_from_config(cfg),
        mode=mode,
        method=method,
        step=cfg.loop.sample_period,
        kp=kp,
        kd=kd,
        bound=cfg.loop.divergence_bound,
    )


def key_numbers(cfg, arm, run):
    """Mean torque in each phase (and the rigid arm's), peak torque, final errors, divergence."""
    k = cfg.task
    t = run.t
    ph1 = (t >= k.start) & (t < k.start + k.duration / 2)
    ph2 = (t >= k.start + k.duration / 2) & (t < k.start + k.duration)
    _, yd, ydd = spring_link.profiles.bang_bang(t, k.start, k.duration, k.accel)
    rigid = spring_link.rigid_torque(arm, ydd, yd)
    y_lam, y_tip = run.output(arm, run.lam), run.output(arm, 1.0)
    end = t >= k.start + k.duration
    ok = np.isfinite(run.u)
    return {
        "lambda": run.lam,
        "lambda0": run.lambda0,
        "mean_torque_accel": float(np.mean(run.u[ph1 & ok])) if np.any(ph1 & ok) else None,
        "mean_torque_brake": float(np.mean(run.u[ph2 & ok])) if np.any(ph2 & ok) else None,
        "rigid_torque_accel": float(np.mean(rigid[ph1])),
        "rigid_torque_brake": float(np.mean(rigid[ph2])),
        "peak_torque": float(np.nanmax(np.abs(run.u))),
        "output_error_max": float(np.nanmax(np.abs(y_lam - run.y_des))),
        "tip_error_max": float(np.nanmax(np.abs(y_tip - run.y_des))),
        "tip_error_final": float(y_tip[-1] - run.y_des[-1]) if run.diverged_at is None else None,
        "tip_error_rms_after_move": float(np.sqrt(np.mean((y_tip[end] - run.y_des[end]) ** 2)))
        if run.diverged_at is None
        else None,
        "diverged_at": run.diverged_at,
    }


def write_figures(out):
    from . import plots

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    numbers = {}
    for name, (file, lam) in FIGURES.items():
        cfg = config.load(CONFIGS / file)
        arm, run = run_case(cfg, lam)
        numbers[name] = key_numbers(cfg, arm, run)
        title = (
            f"{'Fig. ' + name[3:] if name.startswith('fig') else 'lambda > lambda0'}: lambda = {lam:g}, "
            f"lambda0 = {spring_link.lambda0(arm):.3g}"
        )
        plots.deluca_figure(arm, run, out / f"deluca_{name}.png", title)
    cfg = config.load(CONFIGS / "deluca_uniform.toml")
    plots.spring_locus_figure(spring_link.SpringLink.from_config(cfg), out / "deluca_zero_dynamics.png")
    return numbers


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    numbers = write_figures(argv[0] if argv else "build/figures")
    print(json.dumps(numbers, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
