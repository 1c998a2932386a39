"""Benchmark of the rig's effects in the plant (flexarm.rig): how close the sub-step scheme comes
to the closed forms and exact events, per number of sub-steps (docs/rig.md).

Prints, for plant.substeps 4, 8, 16: the breakaway voltage against R F_s r_1 / K_tau (ramp of
1 mV per step), the stop of a sliding carriage against the exact event of the same linear plant
(and the scheme's bound F_c g h / 2), the largest excursion of a stuck carriage under a ringing
beam (h^2: no creep), the lost motion of a reversal through the dead band against its closed
form, and the compliant drive's first frequencies against the exact frequency equation.
Informational: no goal (the tests hold the bounds).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from flexarm import config, modes, rig
from flexarm.paths import DEFAULT_CONFIG

SUBSTEPS = (4, 8, 16)


def _variant(cfg, **fields):
    d = cfg.to_dict()
    for name, value in fields.items():
        sec, _, f = name.partition(".")
        d.setdefault(sec, {})[f] = value
    return config.validate(d)


def breakaway(cfg, sub: int) -> tuple[float, float]:
    """(u_b closed form, the voltage of the step in which the carriage slipped) for F_s = 0.3 N."""
    c = _variant(cfg, **{"rig.coulomb_friction": 0.2, "rig.static_friction_ratio": 1.5, "plant.substeps": sub})
    st = rig.RigStepper(c)
    m = c.motor
    ub = m.resistance * st.effects.static * c.carriage.pinion_radius / m.torque_constant
    k = 0
    while st.stuck:
        st.step(k * 1e-3)
        k += 1
    return ub, (k - 1) * 1e-3


def stop_error(cfg, sub: int) -> tuple[float, float]:
    """(scheme - exact event, the bound F_c g h / 2) of the stop of a carriage sliding at 1 V."""
    Fc = 0.2
    c = _variant(cfg, **{"rig.coulomb_friction": Fc, "plant.substeps": sub, "beam.kelvin_voigt": 0.05})
    st = rig.RigStepper(c)
    for _ in range(2000):
        st.step(1.0)
    x1 = st.x.copy()
    stop = None
    for _ in range(300):
        st.step(0.0)
        if st.stuck and stop is None:
            stop = st.y[1]
    _, x_stop = exact_stop(st, x1, Fc)
    h = c.loop.sample_period / sub
    return float(stop - st._C[1] @ x_stop), Fc * st.modes[(False, False)].g * h / 2


def exact_stop(st: rig.RigStepper, x1: np.ndarray, Fc: float) -> tuple[float, np.ndarray]:
    """The reference of a sliding carriage's stop at 0 V from state x1: the same linear plant
    with -F_c held, its velocity's zero found exactly (matrix exponentials, Brent); (t, state)."""
    p = st.model
    nx = p._nx
    aug = np.zeros((nx + 5, nx + 5))
    aug[:nx, :nx], aug[:nx, nx:] = p.A, p.B
    w = np.array([0.0, 0.0, 0.0, -Fc, 0.0]) * p.input_scale()

    def state(t):
        E = sla.expm(aug * t / p.scales.T0)
        return E[:nx, :nx] @ x1 + E[:nx, nx:] @ w

    t_stop = brentq(lambda t: st._rows["base_velocity"] @ state(t), 0.01, 0.3, xtol=1e-14)
    return t_stop, state(t_stop)


def stuck_excursion(cfg, sub: int) -> float:
    """Largest carriage excursion (m) while stuck at half the breakaway voltage, a tip pulse ringing the beam."""
    c = _variant(cfg, **{"rig.coulomb_friction": 0.2, "plant.substeps": sub})
    st = rig.RigStepper(c)
    m = c.motor
    u = 0.5 * m.resistance * 0.2 * c.carriage.pinion_radius / m.torque_constant
    xs = []
    for k in range(3000):
        st.step(u, F=0.02 if 100 <= k < 150 else 0.0)
        xs.append(st.y[1])
    return float(np.max(np.abs(np.array(xs) - xs[0])))


def lost_motion(cfg, sub: int) -> tuple[float, float]:
    """(measured, closed form b + (2 F_c + c_s (|v_f| + |v_b|)) / k) of a reversal at +-1 V."""
    b, comp, Fc = 2e-4, 2e-5, 0.3
    c = _variant(
        cfg,
        **{
            "drive.compliance": comp,
            "drive.backlash": b,
            "rig.coulomb_friction": Fc,
            "task.force_amplitude": 0.0,
            "task.moment_amplitude": 0.0,
            "beam.kelvin_voigt": 0.02,
            "plant.substeps": sub,
        },
    )
    st = rig.RigStepper(c)
    seen = []
    for u in (1.0, -1.0):
        for _ in range(1500):
            st.step(u)
        seen.append((float(st._rows["base_velocity"] @ st.x), st.y[6] - st.y[1]))
    (vf, df), (vb, db) = seen
    return df - db, b + (2 * Fc + c.carriage.rack_damping * (abs(vf) + abs(vb))) * comp


def two_mass_exact(cfg, k: float, count: int) -> np.ndarray:
    """The rack system's exact frequencies with the motor on a spring k: carriage mass
    M_0 + m_m k / (k - m_m omega^2) in the frequency equation, cleared of its pole."""
    s = modes.scales(cfg)
    m, r1 = cfg.motor, cfg.carriage.pinion_radius
    mm = (m.rotor_inertia / r1**2 + m.shaft_inertia / m.shaft_radius**2) / s.mass
    mc = cfg.carriage.mass / s.mass
    kn = k * s.length**3 / s.EI

    def f(beta):
        a = modes.frequency_determinant(beta, s.mu, s.j, 0.0)
        b = modes.frequency_determinant(beta, s.mu, s.j, 1.0) - a
        return (kn - mm * beta**4) * (a + b * mc) + b * mm * kn

    roots: list[float] = []
    b0 = 0.05
    while len(roots) < count:
        b1 = b0 * 1.002
        if f(b0) * f(b1) < 0:
            roots.append(brentq(f, b0, b1, xtol=1e-14))
        b0 = b1
    return np.array(roots) ** 2 / s.T0


def main() -> int:
    cfg = config.load(DEFAULT_CONFIG)
    print(
        "sub-steps  breakaway V (closed form)  stop - exact event (bound)  stuck excursion  lost motion (closed form)"
    )
    for sub in SUBSTEPS:
        ub, got = breakaway(cfg, sub)
        err, bound = stop_error(cfg, sub)
        lm, lm_closed = lost_motion(cfg, sub)
        print(
            f"{sub:>9}  {got:.3f} ({ub:.3f})" + " " * 13 + f"{err:+.2e} m ({bound:.1e})"
            f"      {stuck_excursion(cfg, sub):.2e} m       {lm:.4e} m ({lm_closed:.4e})"
        )
    c = _variant(cfg, **{"drive.compliance": 2e-5})
    fe_hz = rig.RigStepper(c).model.natural_frequencies()[:4] / (2 * math.pi)
    exact_hz = two_mass_exact(c, 1 / 2e-5, 4) / (2 * math.pi)
    print("compliant drive (2e-5 m/N), first frequencies Hz (FE, 20 elements) against the exact equation:")
    print("  " + "  ".join(f"{g:.4f} ({e:.4f}, {g / e - 1:+.1e})" for g, e in zip(fe_hz, exact_hz)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
