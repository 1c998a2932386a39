"""The wrench recursion for one problem, in scalar arithmetic (the fast single-problem path)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .recursion import Statics, _along_axis, _chain
from .so3 import rot_z

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["wrench_recursion", "jacobian_G", "base_wrench", "joint_constants"]


def _rodrigues_coefficients_1(t2: float):
    """_rodrigues_coefficients for one float (same series below t^2 = 1e-6)."""
    if t2 < 1e-6:
        return 1 - t2 / 6 + t2**2 / 120, 0.5 - t2 / 24 + t2**2 / 720, 1 / 6 - t2 / 120 + t2**2 / 5040
    t = math.sqrt(t2)
    st = math.sin(t)
    return st / t, (1 - math.cos(t)) / t2, (t - st) / (t2 * t)


def _rx_series(ca: float, sa: float, x: float, y: float, t0: float, t1: float, t2: float, tt: float):
    """Rx(alpha) (I + x K + y (t t^T - tt I)), K = skew(t), as 9 floats row by row: R_flex
    (x, y = ka, kb) and its tangent map J_flex (x, y = kb, kc) share this form."""
    b01, b02, b12 = y * t0 * t1, y * t0 * t2, y * t1 * t2
    r00, r01, r02 = 1 + y * (t0 * t0 - tt), b01 - x * t2, b02 + x * t1
    r10, r11, r12 = b01 + x * t2, 1 + y * (t1 * t1 - tt), b12 - x * t0
    r20, r21, r22 = b02 - x * t1, b12 + x * t0, 1 + y * (t2 * t2 - tt)
    return (
        r00,
        r01,
        r02,
        ca * r10 - sa * r20,
        ca * r11 - sa * r21,
        ca * r12 - sa * r22,
        sa * r10 + ca * r20,
        sa * r11 + ca * r21,
        sa * r12 + ca * r22,
    )


_COMPLIANCE_PATTERN = ((0, 0), (1, 1), (1, 5), (5, 1), (5, 5), (2, 2), (2, 4), (4, 2), (4, 4), (3, 3))


def joint_constants(arm: Arm, i: int) -> tuple:
    """What _recursion_one needs of joint i, as floats, taken from the arrays of `arm`."""
    C = arm.C[i]
    rest = C.copy()
    for r, k in _COMPLIANCE_PATTERN:
        rest[r, k] = 0.0
    assert not rest.any(), "the link compliance is not the eq. 11 pattern"
    jt = arm.joints[i]
    RZ = rot_z(jt.theta)  # the fixed rotation of a prismatic joint
    return (
        bool(arm.revolute[i]),
        jt.theta,
        jt.d,
        float(arm.cj[i]),
        float(arm.RM[i, 1, 1]),
        float(arm.RM[i, 2, 1]),
        float(arm.pM[i, 0]),
        float(RZ[0, 0]),
        float(RZ[1, 0]),
    ) + tuple(float(C[r, k]) for r, k in _COMPLIANCE_PATTERN)


def _recursion_one(arm: Arm, q, w_E, jacobian: bool = True, full: bool = False):
    """wrench_recursion_batch for one problem, on Python floats: the fast single-problem path.

    It exists because a single correction runs the recursion ~9 times on batches of one, where
    numpy's per-call overhead (~50 calls per joint) dominated the arithmetic: on 3-vectors and
    3x3 matrices, floats and the math module are several times faster. It is the same model
    written out per component: eq. 11 applied through its ten non-zero entries, R_flex by
    Rodrigues' formula, the 6x6 wrench transforms as 3x3 rotations and cross products, and the
    tangents d w_i / d q_j only for the joints j at or beyond i (the others are zero). Tied to
    the batched recursion by tests (values and G to rounding on arms with twists, offsets and
    prismatic joints). Returns (^B w (6,), G (6, n) or None), or the full Statics with `full`.
    """
    n = arm.n
    f0, f1, f2, m0, m1, m2 = (float(x) for x in w_E)
    tangents: list = []  # d w_i / d q_j for j = n-1, n-2, ..., i (seeded at joint j)
    if full:
        W, rows = [(f0, f1, f2, m0, m1, m2)], []
    for i in range(n - 1, -1, -1):
        (rev, theta, d, c, ca, sa, a, RZc, RZs, C00, C11, C15, C51, C55, C22, C24, C42, C44, C33) = arm._constants[i]
        # eq. 11: (dd, dtheta) of the link end, then R_flex and its tangent (Rodrigues)
        u0, u1, u2 = C00 * f0, C11 * f1 + C15 * m2, C22 * f2 + C24 * m1
        t0, t1, t2 = C33 * m0, C42 * f2 + C44 * m1, C51 * f1 + C55 * m2
        tt = t0 * t0 + t1 * t1 + t2 * t2
        ka, kb, kc = _rodrigues_coefficients_1(tt)
        # R_B = Rx(alpha) R_flex, R_flex = I + ka K + kb (t t^T - tt I), K = skew(t)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rx_series(ca, sa, ka, kb, t0, t1, t2, tt)
        p0, p1, p2 = a + u0, ca * u1 - sa * u2, sa * u1 + ca * u2  # p_B
        g0 = r00 * f0 + r01 * f1 + r02 * f2  # f_J = R_B f
        g1 = r10 * f0 + r11 * f1 + r12 * f2
        g2 = r20 * f0 + r21 * f1 + r22 * f2
        h0 = r00 * m0 + r01 * m1 + r02 * m2  # m_B = R_B m
        h1 = r10 * m0 + r11 * m1 + r12 * m2
        h2 = r20 * m0 + r21 * m1 + r22 * m2
        n0 = p1 * g2 - p2 * g1 + h0  # m_J = p_B x f_J + m_B
        n1 = p2 * g0 - p0 * g2 + h1
        n2 = p0 * g1 - p1 * g0 + h2
        tau = n2 if rev else g2
        dl = c * tau
        if rev:
            phi = theta + q[i] + dl
            cz, sz, pz = math.cos(phi), math.sin(phi), d
        else:
            cz, sz, pz = RZc, RZs, d + q[i] + dl
        F0, F1 = cz * g0 - sz * g1, sz * g0 + cz * g1  # R_J f_J
        M0, M1 = cz * n0 - sz * n1, sz * n0 + cz * n1  # R_J m_J
        if jacobian:
            # tangent of R_B: omega_B = Rx(alpha) J_flex dtheta, J_flex = I + kb K + kc (t t^T - tt I)
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = _rx_series(ca, sa, kb, kc, t0, t1, t2, tt)
            out = []
            for df0, df1, df2, dm0, dm1, dm2 in tangents:
                du0, du1, du2 = C00 * df0, C11 * df1 + C15 * dm2, C22 * df2 + C24 * dm1
                dt0, dt1, dt2 = C33 * dm0, C42 * df2 + C44 * dm1, C51 * df1 + C55 * dm2
                o0 = j00 * dt0 + j01 * dt1 + j02 * dt2  # omega_B
                o1 = j10 * dt0 + j11 * dt1 + j12 * dt2
                o2 = j20 * dt0 + j21 * dt1 + j22 * dt2
                dp0, dp1, dp2 = du0, ca * du1 - sa * du2, sa * du1 + ca * du2
                # d f_J = omega_B x f_J + R_B df
                x0 = o1 * g2 - o2 * g1 + r00 * df0 + r01 * df1 + r02 * df2
                x1 = o2 * g0 - o0 * g2 + r10 * df0 + r11 * df1 + r12 * df2
                x2 = o0 * g1 - o1 * g0 + r20 * df0 + r21 * df1 + r22 * df2
                # d m_J = dp_B x f_J + p_B x d f_J + omega_B x m_B + R_B dm
                y0 = dp1 * g2 - dp2 * g1 + p1 * x2 - p2 * x1 + o1 * h2 - o2 * h1 + r00 * dm0 + r01 * dm1 + r02 * dm2
                y1 = dp2 * g0 - dp0 * g2 + p2 * x0 - p0 * x2 + o2 * h0 - o0 * h2 + r10 * dm0 + r11 * dm1 + r12 * dm2
                y2 = dp0 * g1 - dp1 * g0 + p0 * x1 - p1 * x0 + o0 * h1 - o1 * h0 + r20 * dm0 + r21 * dm1 + r22 * dm2
                dphi = c * (y2 if rev else x2)
                e0, e1 = cz * x0 - sz * x1, sz * x0 + cz * x1  # R_J d f_J
                k0, k1 = cz * y0 - sz * y1, sz * y0 + cz * y1  # R_J d m_J
                if rev:  # omega_J = dphi e_z
                    e0, e1 = e0 - dphi * F1, e1 + dphi * F0
                    out.append((e0, e1, x2, k0 - dphi * M1 - pz * e1, k1 + dphi * M0 + pz * e0, y2))
                else:  # dp_J = dphi e_z
                    out.append((e0, e1, x2, k0 - pz * e1 - dphi * F1, k1 + pz * e0 + dphi * F0, y2))
            # d q_i / d q_i = 1, with d w_i = 0
            if rev:
                out.append((-F1, F0, 0.0, -M1 - pz * F0, M0 - pz * F1, 0.0))
            else:
                out.append((0.0, 0.0, 0.0, -F1, F0, 0.0))
            tangents = out
        # w_{i-1} = (R_J f_J, p_J x R_J f_J + R_J m_J), p_J = (0, 0, pz)
        f0, f1, f2, m0, m1, m2 = F0, F1, g2, M0 - pz * F1, M1 + pz * F0, n2
        if full:
            W.append((f0, f1, f2, m0, m1, m2))
            # deformed T_{i-1,i}: R_J R_B, p_J + R_J p_B
            rows.append(
                (
                    tau,
                    dl,
                    (u0, u1, u2, t0, t1, t2),
                    (
                        (cz * r00 - sz * r10, cz * r01 - sz * r11, cz * r02 - sz * r12, cz * p0 - sz * p1),
                        (sz * r00 + cz * r10, sz * r01 + cz * r11, sz * r02 + cz * r12, sz * p0 + cz * p1),
                        (r20, r21, r22, pz + p2),
                        (0.0, 0.0, 0.0, 1.0),
                    ),
                )
            )
    G = np.array(tangents[::-1]).T if jacobian else None
    if not full:
        return np.array((f0, f1, f2, m0, m1, m2)), G
    torque, delta, U, Tr = (np.array(x) for x in zip(*rows[::-1]))
    return Statics(
        q=np.array(q, dtype=float),
        wrench=np.array(W[::-1]),
        torque=torque,
        joint_deflection=delta,
        link_deflection=U,
        equivalent_rotation=delta + _along_axis(arm, U),
        transforms=Tr,
        pose=_chain(Tr),
        G=G,
    )


def wrench_recursion(arm: Arm, q, w_E, jacobian: bool = False) -> Statics:
    """Eq. 19 for one set-point q (n,) and one measured tip wrench ^E w (6,) (the fast path)."""
    return _recursion_one(arm, np.asarray(q, dtype=float), w_E, jacobian, full=True)


def jacobian_G(arm: Arm, q, w_E) -> np.ndarray:
    """G = d(^B K_E ^E w)/dq (sec. 4.2), analytic, with ^E w held constant."""
    G = wrench_recursion(arm, q, w_E, jacobian=True).G
    assert G is not None
    return G


def base_wrench(arm: Arm, q, w_E) -> np.ndarray:
    """^B w = ^B K_E ^E w (Bicchi & Melchiorri eq. 13)."""
    return wrench_recursion(arm, q, w_E).wrench[0]
