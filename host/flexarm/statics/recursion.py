"""The wrench recursion w_{i-1} = K_i w_i (Bicchi & Melchiorri eq. 19) on a stack of problems,
with its exact Jacobian G = d(^B w)/dq in forward mode."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .so3 import _T, _ez_cross, _mv, _rotation_and_jacobian, rot_z, skew, wrench_transform

if TYPE_CHECKING:
    from .arm import Arm

__all__ = ["Statics", "wrench_recursion_batch"]


@dataclass
class Statics:
    """Everything the recursion of eq. 19 yields at set-points q under ^E w.

    Arrays carry a leading batch axis when the recursion ran on a stack of problems.
    """

    q: np.ndarray  # (n,) set-points [rad or m]
    wrench: np.ndarray  # (n+1, 6) w_i in frame i about its origin; [0] = ^B w, [n] = ^E w
    torque: np.ndarray  # (n,) joint torque [N m] (force [N] for prismatic joints)
    joint_deflection: np.ndarray  # (n,) delta_i [rad or m]
    link_deflection: np.ndarray  # (n, 6) (dd, dtheta) of link i's end, frame i [m, rad]
    equivalent_rotation: np.ndarray  # (n,) delta_i + link end rotation about the joint axis
    transforms: np.ndarray  # (n, 4, 4) deformed T_{i-1,i}
    pose: np.ndarray  # (4, 4) deformed ^B T_E
    G: np.ndarray | None = None  # (6, n) d(^B w)/dq

    @property
    def K_BE(self) -> np.ndarray:
        """Eq. 20: ^B K_E = K_1 K_2 ... K_n, each K_i the eq. 12 transform of T_{i-1,i}."""
        K = np.eye(6)
        for T in self.transforms:
            K = K @ wrench_transform(T[:3, :3], T[:3, 3])
        return K

    def __getitem__(self, b) -> Statics:
        """One problem of a batch."""
        fields = (
            "q",
            "wrench",
            "torque",
            "joint_deflection",
            "link_deflection",
            "equivalent_rotation",
            "transforms",
            "pose",
            "G",
        )
        values: dict[str, Any] = {f: v[b] if (v := getattr(self, f)) is not None else None for f in fields}
        return Statics(**values)


def wrench_recursion_batch(arm: Arm, Q, W_E, jacobian: bool = False) -> Statics:
    """Eq. 19 on a stack of B problems: Q (B, n) set-points, W_E (B, 6) or (6,) tip wrenches.

    Runs w_{i-1} = K_kin(q_i) K_joint(tau_i) K_flex(w_i) w_i from the tip (w_n = ^E w) to the base.
    With `jacobian`, also propagates the tangents d w_i/dq_j for all n joints (forward mode) and
    returns G = d ^B w / dq, exact for this model (deflections included, ^E w held constant).
    """
    n = arm.n
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    B = Q.shape[0]
    W = np.zeros((B, n + 1, 6))
    W[:, n] = W_E
    torque, delta = np.zeros((B, n)), np.zeros((B, n))
    U = np.zeros((B, n, 6))
    Tr = np.zeros((B, n, 4, 4))
    Tr[..., 3, 3] = 1.0
    dW = np.zeros((B, n, 6)) if jacobian else None
    for i in range(n - 1, -1, -1):  # link i + 1 in the paper's 1-based count
        jt, rev, c = arm.joints[i], arm.revolute[i], arm.cj[i]
        wk = W[:, i + 1]
        u = wk @ arm.C[i].T  # eq. 11: (dd, dtheta) of the link end
        Rf, Jf = _rotation_and_jacobian(u[:, 3:])
        RB = arm.RM[i] @ Rf  # Tx(a) Rx(alpha) F_flex
        pB = arm.pM[i] + u[:, :3] @ arm.RM[i].T
        fJ = _mv(RB, wk[:, :3])
        mB = _mv(RB, wk[:, 3:])
        SpB = skew(pB)
        mJ = _mv(SpB, fJ) + mB  # wrench just after the joint spring
        tau = mJ[:, 2] if rev else fJ[:, 2]
        dl = c * tau  # joint deflection (encoder before spring)
        pJ = np.zeros((B, 3))
        if rev:
            RJ = rot_z(jt.theta + Q[:, i] + dl)
            pJ[:, 2] = jt.d
        else:
            RJ = rot_z(jt.theta)  # (3, 3), broadcast over the batch
            pJ[:, 2] = jt.d + Q[:, i] + dl
        f0 = _mv(RJ, fJ)
        RmJ = _mv(RJ, mJ)
        SpJ = skew(pJ)
        W[:, i, :3] = f0
        W[:, i, 3:] = _mv(SpJ, f0) + RmJ
        Tr[:, i, :3, :3] = RJ @ RB
        Tr[:, i, :3, 3] = pJ + _mv(RJ, pB)
        torque[:, i], delta[:, i], U[:, i] = tau, dl, u
        if jacobian:
            # Tangents (B, n, .) over the n directions q_j; rotations as spatial rates omega with
            # dR = skew(omega) R, so every product rule is a cross product.
            dw = dW
            assert dw is not None
            du = dw @ arm.C[i].T  # eq. 11 is linear in w
            omB = du[..., 3:] @ _T(arm.RM[i] @ Jf)
            dpB = du[..., :3] @ arm.RM[i].T
            # a x b for a stack a (B, n, 3) and one b (B, 3) per problem is a @ skew(b)
            RBt = _T(RB)
            SfJ = skew(fJ)
            dfJ = omB @ SfJ + dw[..., :3] @ RBt
            dmJ = dpB @ SfJ - dfJ @ SpB + omB @ skew(mB) + dw[..., 3:] @ RBt
            dphi = c * (dmJ[..., 2] if rev else dfJ[..., 2])
            dphi[:, i] += 1.0  # d q_i / d q_i
            RJt = _T(RJ)
            df = dfJ @ RJt
            dm = dmJ @ RJt
            if rev:  # omega_J = dphi e_z, p_J fixed
                df = df + dphi[..., None] * _ez_cross(f0)[:, None]
                dm = dm + dphi[..., None] * _ez_cross(RmJ)[:, None] - df @ SpJ
            else:  # dp_J = dphi e_z, R_J fixed
                dm = dm - df @ SpJ + dphi[..., None] * _ez_cross(f0)[:, None]
            dW = np.concatenate((df, dm), axis=-1)
    return Statics(
        q=Q,
        wrench=W,
        torque=torque,
        joint_deflection=delta,
        link_deflection=U,
        equivalent_rotation=delta + _along_axis(arm, U),
        transforms=Tr,
        pose=_chain(Tr.swapaxes(0, 1)),
        G=_T(dW) if jacobian else None,
    )


def _chain(Tr):
    """^B T_E = T_{0,1} T_{1,2} ... from the sequence of (stacks of) link transforms."""
    pose = Tr[0]
    for T in Tr[1:]:
        pose = pose @ T
    return pose


def _along_axis(arm: Arm, U):
    """The link end deflection along (prismatic) or about (revolute) the joint axis."""
    return np.where(arm.revolute, np.sum(U[..., 3:] * arm.axis, -1), np.sum(U[..., :3] * arm.axis, -1))
