"""Closed-loop simulation of De Luca's spring link (lambda = 0.6, PD on y): wall time per
simulated second with De Luca's RK2 at 1 ms beside scipy's solve_ivp (DOP853, rtol 1e-11, and
RK45 at rtol 1e-6) on the same equations; plus the rack arm's firmware-law pre-check.
"""

from __future__ import annotations

import time

import numpy as np

from .. import config
from ..inversion import deluca, firmware, spring_link


def _time(fn, repeat=3):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    cfg = config.load(deluca.CONFIGS / "deluca_uniform.toml")
    arm = spring_link.SpringLink.from_config(cfg, 0.6)
    kp, kd = spring_link.pd_gains(cfg.loop.pd_natural_frequency, cfg.loop.pd_damping_ratio)
    task = spring_link.task_from_config(cfg)
    horizon = task["end_time"]
    rows = []
    t_rk2, rk2 = _time(lambda: spring_link.simulate(arm, task, "closed", "rk2", 1e-3, kp, kd))
    rows.append(("RK2 (midpoint), h = 1 ms", t_rk2, rk2, 2 * rk2.t.size))
    t_ref, ref = _time(lambda: spring_link.simulate(arm, task, "closed", "reference", 1e-3, kp, kd), repeat=1)
    rows.append(("solve_ivp DOP853, rtol 1e-11", t_ref, ref, None))

    from scipy.integrate import solve_ivp

    from ..inversion import general, profiles

    def rhs(tt, x):
        y, yd, ydd = profiles.bang_bang(tt, task["start"], task["duration"], task["accel"])
        qdd, _ = general.closed_loop_rhs(arm, x[:2], x[2:], y, yd, ydd, kp, kd)
        return np.r_[x[2:], qdd]

    def rk45():
        edges = profiles.bang_bang_breakpoints(task["start"], task["duration"])
        x = np.zeros(4)
        nfev = 0
        a = 0.0
        for b in [e for e in edges if e > 0] + [horizon]:
            if b <= a:
                continue
            sol = solve_ivp(rhs, (a, b), x, method="RK45", rtol=1e-6, atol=1e-9)
            x, nfev, a = sol.y[:, -1], nfev + sol.nfev, b
        return x, nfev

    t45, (x45, nfev45) = _time(rk45, repeat=1)
    print(
        f"De Luca's closed loop (spring link, lambda = 0.6, lambda0 = {spring_link.lambda0(arm):.3f}), "
        f"{horizon:g} s simulated"
    )
    print(f"{'integrator':32s} {'wall s / sim s':>15s} {'q2 error at end (rad)':>22s}")
    q_ref = ref.q[-1]
    for name, t, run, _ in rows:
        print(f"{name:32s} {t / horizon:15.4f} {abs(run.q[-1, 1] - q_ref[1]):22.3e}")
    print(
        f"{'solve_ivp RK45, rtol 1e-6':32s} {t45 / horizon:15.4f} {abs(x45[1] - q_ref[1]):22.3e}"
        f"   ({nfev45} rhs evaluations)"
    )

    rack_cfg = config.load(deluca.CONFIGS / "default.toml")
    refs = firmware.firmware_references(rack_cfg, source="fft")
    print(
        f"\nrack arm: firmware law ({rack_cfg.loop.modes}-mode Kalman model), "
        f"{refs['t'][-1]:g} s at {rack_cfg.loop.sample_period * 1e3:g} ms"
    )
    print(f"{'plant':28s} {'wall s / sim s':>15s} {'tip RMS (m)':>12s} {'peak V':>8s}")
    for plant in ("modal", "fe"):
        t_loop, res = _time(lambda plant=plant: firmware.closed_loop_check(rack_cfg, refs=refs, plant=plant), repeat=1)
        print(f"{res['plant']:28s} {t_loop / refs['t'][-1]:15.4f} {res['tip_rms']:12.3e} {res['peak_volts']:8.3f}")
    return 0
