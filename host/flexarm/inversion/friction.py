"""Coulomb friction feed-forward: the volts that carry the carriage's Coulomb friction along the
inverse's own carriage path.

The exact inverse (flexarm.beam.inverse_dynamics) is that of the linear arm: its armature volts
u(t) move the carriage along w_b(t) when nothing but viscous damping acts on it. With Coulomb
friction F_c between carriage and rack (``[rig] coulomb_friction``, docs/rig.md) the
carriage's balance gains a term, g u = M x'' + c_t x' - S + F_c sgn(x'), g = K_tau/(R r_1) the
force per volt. Along the inverse's path x' = w_b' the friction is known wherever the carriage
moves, so the volts that keep the same path are

    u_F(t) = (R r_1 / K_tau) F_c s(w_b'(t)),   s(v) = sgn(v) where |v| >= v_band, else 0:

where the reference carriage is at rest friction is a reaction (any |f| <= F_s holds it):
nothing to add. Without it the carriage's path falls short by about F_c / c_t per second of
slide (c_t's velocity deficit under a steady F_c), which no linear table can remove
(docs/identify.md, the acceptance's numbers).

v_band = BAND x the reference's peak carriage speed: wide against the inverse's residue at rest
(the default arm's w_b' is below 4.2e-7 m/s outside the move, 2.4e-6 of its 0.175 m/s peak), so
a resting reference adds nothing, and narrow against the speeds of the slide, so the friction is
carried almost from breakaway on. It is the design's friction that is compensated: a config
without ``[rig]`` (or with F_c = 0) keeps the linear inverse's volts bit for bit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BAND", "coulomb", "volts", "feedforward"]

BAND = 1e-4  # v_band over the reference's peak carriage speed


def coulomb(cfg) -> float:
    """The config's Coulomb friction F_c [N] (0 without a [rig] section)."""
    return float(cfg.rig.coulomb_friction) if "rig" in cfg else 0.0


def volts(cfg, t: np.ndarray, w_b: np.ndarray) -> np.ndarray:
    """u_F on the grid t of the carriage path w_b (module doc); zeros when F_c = 0."""
    t = np.asarray(t, float)
    w_b = np.asarray(w_b, float)
    f_c = coulomb(cfg)
    if f_c == 0.0 or w_b.size < 2:
        return np.zeros_like(w_b)
    v = np.gradient(w_b, t)
    peak = float(np.max(np.abs(v)))
    if peak == 0.0:
        return np.zeros_like(w_b)
    s = np.where(np.abs(v) >= BAND * peak, np.sign(v), 0.0)
    m = cfg.motor
    return (m.resistance * cfg.carriage.pinion_radius / m.torque_constant) * f_c * s


def feedforward(cfg, t: np.ndarray, w_b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The inverse's volts u with u_F added; u itself (the same array, bit for bit) when F_c = 0."""
    if coulomb(cfg) == 0.0:
        return u
    return np.asarray(u, float) + volts(cfg, t, w_b)
