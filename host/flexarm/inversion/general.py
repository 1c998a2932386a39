"""The general form of De Luca, Lucibello & Ulivi: B(q) q'' + n(q, q') = G(q) u, y = h(q).

A model is any object with the methods below (all numpy, one configuration at a time):

    inertia(q) -> B (n x n)          bias(q, qd) -> n(q, q') (n)     input_matrix(q) -> G (n x m)
    output(q) -> y (m)               output_jacobian(q) -> J (m x n)
    output_curvature(q, qd) -> J'(q, q') q' = h_{k,ij} q'_i q'_j (m)

Every function here is one equation of De Luca, Lucibello & Ulivi, named after it; the generators (eq. 2, 5) and
the closed loop (eq. 6-7) are right-hand sides that the integrators in `flexarm.inversion.integrate`
step.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "DecouplingSingular",
    "forward_acceleration",
    "inversion_input",
    "full_order_rhs",
    "closed_loop_rhs",
    "reduced_order_coordinates",
    "reduced_order_rhs",
]


class DecouplingSingular(ValueError):
    """A(q) = J D G is singular: the output's acceleration does not depend on the input."""


def forward_acceleration(model, q, qd, u):
    """q'' = D(q) [G(q) u - n(q, q')], the arm's dynamics solved for the accelerations."""
    B = model.inertia(q)
    return np.linalg.solve(B, model.input_matrix(q) @ np.atleast_1d(u) - model.bias(q, qd))


def inversion_input(model, q, qd, v):
    """u* = A^-1 [v + J D n - J' q'] (eq. 1 and 6): the input that makes y'' = v."""
    B = model.inertia(q)
    J = model.output_jacobian(q)
    DG, Dn = np.hsplit(np.linalg.solve(B, np.c_[model.input_matrix(q), model.bias(q, qd)]), [-1])
    A = J @ DG
    scale = np.linalg.norm(J) * np.linalg.norm(DG)
    if A.size == 1:
        singular = not abs(A[0, 0]) > 1e-12 * scale
    else:
        singular = np.linalg.cond(A) > 1e12
    if singular:
        raise DecouplingSingular("decoupling matrix A(q) = J D G is singular: y'' does not depend on u")
    rhs = np.atleast_1d(v) + J @ Dn[:, 0] - model.output_curvature(q, qd)
    return np.linalg.solve(A, rhs)


def full_order_rhs(model, q, qd, ydd_des):
    """Eq. 2: the full dynamics under u* with v = y''_des; returns (q'', u)."""
    u = inversion_input(model, q, qd, ydd_des)
    return forward_acceleration(model, q, qd, u), u


def closed_loop_rhs(model, q, qd, y_des, yd_des, ydd_des, kp, kd):
    """Eq. 6-7 with PD on y: v = y''_d + Kd (y'_d - y') + Kp (y_d - y); returns (q'', u)."""
    y = model.output(q)
    yd = model.output_jacobian(q) @ qd
    v = ydd_des + kd * (yd_des - yd) + kp * (y_des - y)
    u = inversion_input(model, q, qd, v)
    return forward_acceleration(model, q, qd, u), u


def reduced_order_coordinates(model, qa, qad, y_des, yd_des, free):
    """Eq. 4 for a linear output y = J q: q^b and q^b' from y_des, y'_des and q^a, q^a'.

    `free` is the boolean mask of the coordinates q^a the reduced generator integrates; the others
    (q^b, as many as outputs) must have a nonsingular block J^b.
    """
    J = model.output_jacobian(np.zeros(free.size))
    Ja, Jb = J[:, free], J[:, ~free]
    qb = np.linalg.solve(Jb, np.atleast_1d(y_des) - Ja @ qa)
    qbd = np.linalg.solve(Jb, np.atleast_1d(yd_des) - Ja @ qad)
    q = np.empty(free.size)
    qd = np.empty(free.size)
    q[free], q[~free] = qa, qb
    qd[free], qd[~free] = qad, qbd
    return q, qd


def reduced_order_rhs(model, qa, qad, y_des, yd_des, ydd_des, free):
    """Eq. 5: the n - m coordinates q^a under u*, with q^b from eq. 4; returns (q^a'', u, q, q')."""
    q, qd = reduced_order_coordinates(model, qa, qad, y_des, yd_des, free)
    u = inversion_input(model, q, qd, ydd_des)
    qdd = forward_acceleration(model, q, qd, u)
    return qdd[free], u, q, qd
