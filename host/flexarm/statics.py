"""Quasi-static compliance of serial arms and force-error correction (Bicchi & Melchiorri 1990).

The arm is a chain of joints with lumped compliance and slender links with distributed
compliance, described by standard Denavit-Hartenberg parameters (frame i sits at the distal end
of link i):  T_{i-1,i} = Rz(theta_i + q_i + delta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) F_i  for a
revolute joint (d_i + q_i + delta_i for a prismatic one). q_i is the encoder set-point, delta_i
the joint deflection (the encoders sit before the joint spring), F_i the elastic displacement of
the link end. The flexible part of link i is the beam of length a_i along x_i, clamped after the
joint and the rigid offset d_i; its compliance is the seed's eq. 11 in frame i.

The seed's eq. 22-23 mix two DH conventions (R of eq. 22 is Craig's Rx(alpha) Rz(q), P of
eq. 23 is the standard convention's link vector); here both follow the standard convention.

Starting from the wrench ^E w measured in the end-effector frame (= frame n), the recursion
w_{i-1} = K_i w_i (eq. 19) gives the wrench at every joint, the joint torques, the deflections,
the deformed pose and ^B w = ^B K_E ^E w (eq. 12, 18, 20). The Jacobian G = d(^B w)/dq is
propagated analytically (forward mode) through the same recursion, including the dependence of
every deflection on q (the seed's sec. 4.2 keeps only dK_kin/dq; that approximation is off by
the compliance-times-load terms and does not match finite differences).

Units: SI everywhere (m, rad, N, N m); wrenches are 6-vectors (f, m) about the frame origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .loads import task_loads
from .section import beam_section
from .timegrid import loop_grid, time_grid

REVOLUTE = "revolute"
PRISMATIC = "prismatic"


class StuckError(RuntimeError):
    """The solver stopped without a solution: P e in Null(G^T) with e != 0, or no progress."""

    def __init__(self, message: str, q: np.ndarray, V: float, iterations: int):
        super().__init__(message)
        self.q = q
        self.V = V
        self.iterations = iterations


# ---------------------------------------------------------------------------------------------
# Small rigid-body helpers; all work on stacks (..., 3) / (..., 3, 3).

def _skew_basis() -> np.ndarray:
    L = np.zeros((3, 3, 3))
    L[0, 1, 2], L[0, 2, 1] = -1.0, 1.0
    L[1, 0, 2], L[1, 2, 0] = 1.0, -1.0
    L[2, 0, 1], L[2, 1, 0] = -1.0, 1.0
    return L.reshape(3, 9)


_SKEW = _skew_basis()      # skew(v) = (v @ _SKEW).reshape(3, 3): one product instead of six stores


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(v) @ x == v x x."""
    v = np.asarray(v, dtype=float)
    return (v @ _SKEW).reshape(v.shape[:-1] + (3, 3))


def _ez_cross(v):
    """e_z x v."""
    out = np.zeros(v.shape)
    out[..., 0] = -v[..., 1]
    out[..., 1] = v[..., 0]
    return out


def _mv(R, v):
    """R @ v for stacks of matrices and vectors."""
    return (R @ v[..., None])[..., 0]


def _T(R):
    return R.swapaxes(-1, -2)


_RZ_C = np.diag([1.0, 1.0, 0.0])
_RZ_S = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
_RZ_1 = np.diag([0.0, 0.0, 1.0])


def rot_z(angle) -> np.ndarray:
    a = np.asarray(angle, dtype=float)[..., None, None]
    return np.cos(a) * _RZ_C + np.sin(a) * _RZ_S + _RZ_1


def rot_x(angle) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(c) + (3, 3))
    R[..., 0, 0], R[..., 1, 1], R[..., 1, 2], R[..., 2, 1], R[..., 2, 2] = 1.0, c, -s, s, c
    return R


def _rodrigues_coefficients(t2):
    """sin t / t, (1 - cos t)/t^2, (t - sin t)/t^3 as functions of t^2, with series near 0."""
    small = t2 < 1e-6
    if not small.any():
        t = np.sqrt(t2)
        st = np.sin(t)
        return st / t, (1 - np.cos(t)) / t2, (t - st) / (t2 * t)
    t2s = np.where(small, 1.0, t2)
    t = np.sqrt(t2s)
    a = np.where(small, 1 - t2 / 6 + t2**2 / 120, np.sin(t) / t)
    b = np.where(small, 0.5 - t2 / 24 + t2**2 / 720, (1 - np.cos(t)) / t2s)
    c = np.where(small, 1 / 6 - t2 / 120 + t2**2 / 5040, (t - np.sin(t)) / (t2s * t))
    return a, b, c


_I3 = np.eye(3)


def rotation_flex(dtheta: np.ndarray) -> np.ndarray:
    """R_flex: rotation about the axis of dtheta by |dtheta| (seed sec. 4.1, Rodrigues)."""
    return _rotation_and_jacobian(np.asarray(dtheta, dtype=float))[0]


def _rotation_and_jacobian(dtheta: np.ndarray):
    """R_flex(theta) and its tangent J, d R_flex = skew(J dtheta) R_flex (left Jacobian of SO(3))."""
    a, b, c = _rodrigues_coefficients((dtheta * dtheta).sum(-1))
    K = skew(dtheta)
    K2 = K @ K
    a, b, c = a[..., None, None], b[..., None, None], c[..., None, None]
    return _I3 + a * K + b * K2, _I3 + b * K + c * K2


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Inverse of rotation_flex for one matrix (angles below pi)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    t = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return v * (0.5 if t < 1e-8 else t / (2.0 * math.sin(t)))


def wrench_transform_eq12(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """^B K_E of eq. 12/18: [[R, 0], [skew(p) R, R]] maps (f, m) about E's origin to B."""
    K = np.zeros((6, 6))
    K[:3, :3] = R
    K[3:, 3:] = R
    K[3:, :3] = skew(p) @ R
    return K


# ---------------------------------------------------------------------------------------------
# Eq. 11: link compliance.

def link_compliance_eq11(length: float, EA: float, EJy: float, EJz: float, GJo: float) -> np.ndarray:
    """6x6 compliance of a cantilever of `length` along x: (dd, dtheta) = C (f, m) at its free end.

    EJz governs bending in the x-y plane (deflection along y), EJy bending in x-z. The seed's
    first entry 1/EA lacks the length (OCR); it is L/EA. Infinite stiffness means rigid.
    """
    L = length
    C = np.zeros((6, 6))
    C[0, 0] = L / EA
    C[1, 1], C[1, 5], C[5, 1], C[5, 5] = L**3 / (3 * EJz), L**2 / (2 * EJz), L**2 / (2 * EJz), L / EJz
    C[2, 2], C[2, 4], C[4, 2], C[4, 4] = L**3 / (3 * EJy), -L**2 / (2 * EJy), -L**2 / (2 * EJy), L / EJy
    C[3, 3] = L / GJo
    return C


# ---------------------------------------------------------------------------------------------
# The arm.

@dataclass(frozen=True)
class Joint:
    """Joint i and the link i that follows it (standard DH), with their compliances.

    `compliance` is rad/(N m) for a revolute joint, m/N for a prismatic one (0: rigid). The link
    stiffnesses are EA [N], EJ_y and EJ_z [N m^2] (bending about y_i and z_i), GJ_o [N m^2].
    """
    type: str
    a: float
    alpha: float
    d: float
    theta: float
    compliance: float = 0.0
    EA: float = math.inf
    EJy: float = math.inf
    EJz: float = math.inf
    GJo: float = math.inf


@dataclass
class Arm:
    joints: tuple
    n: int = field(init=False)

    def __post_init__(self):
        self.joints = tuple(self.joints)
        self.n = len(self.joints)
        if self.n == 0:
            raise ValueError("an arm needs at least one joint")
        for j in self.joints:
            if j.type not in (REVOLUTE, PRISMATIC):
                raise ValueError(f"joint type {j.type!r}")
        self.revolute = np.array([j.type == REVOLUTE for j in self.joints])
        self.C = np.stack([link_compliance_eq11(j.a, j.EA, j.EJy, j.EJz, j.GJo) for j in self.joints])
        self.RM = np.stack([rot_x(j.alpha) for j in self.joints])            # Tx(a) Rx(alpha)
        self.pM = np.array([[j.a, 0.0, 0.0] for j in self.joints])
        # joint axis z_{i-1} seen in the undeformed frame i
        self.axis = np.array([[0.0, math.sin(j.alpha), math.cos(j.alpha)] for j in self.joints])
        self.cj = np.array([j.compliance for j in self.joints])
        self._constants = tuple(_joint_constants(self, i) for i in range(self.n))

    @classmethod
    def from_config(cls, cfg) -> "Arm":
        """Arm of a `dh_arm` config."""
        return cls(tuple(Joint(j.type, j.a, j.alpha, j.d, j.theta, j.compliance, j.axial_stiffness,
                               j.bending_stiffness_y, j.bending_stiffness_z, j.torsional_stiffness)
                         for j in cfg.joint))

    def rigid_pose(self, q) -> np.ndarray:
        """Forward kinematics without any compliance (what the encoders report)."""
        T = np.eye(4)
        for j, qi in zip(self.joints, q):
            th, d = (j.theta + qi, j.d) if j.type == REVOLUTE else (j.theta, j.d + qi)
            A = np.eye(4)
            A[:3, :3] = rot_z(th) @ rot_x(j.alpha)
            A[:3, 3] = rot_z(th) @ np.array([j.a, 0.0, 0.0]) + np.array([0.0, 0.0, d])
            T = T @ A
        return T


@dataclass
class Statics:
    """Everything the recursion of eq. 19 yields at set-points q under ^E w.

    Arrays carry a leading batch axis when the recursion ran on a stack of problems.
    """
    q: np.ndarray              # (n,) set-points [rad or m]
    wrench: np.ndarray         # (n+1, 6) w_i in frame i about its origin; [0] = ^B w, [n] = ^E w
    torque: np.ndarray         # (n,) joint torque [N m] (force [N] for prismatic joints)
    joint_deflection: np.ndarray   # (n,) delta_i [rad or m]
    link_deflection: np.ndarray    # (n, 6) (dd, dtheta) of link i's end, frame i [m, rad]
    equivalent_rotation: np.ndarray  # (n,) delta_i + link end rotation about the joint axis
    transforms: np.ndarray     # (n, 4, 4) deformed T_{i-1,i}
    pose: np.ndarray           # (4, 4) deformed ^B T_E
    G: np.ndarray | None = None    # (6, n) d(^B w)/dq

    @property
    def K_BE(self) -> np.ndarray:
        """Eq. 20: ^B K_E = K_1 K_2 ... K_n, each K_i the eq. 12 transform of T_{i-1,i}."""
        K = np.eye(6)
        for T in self.transforms:
            K = K @ wrench_transform_eq12(T[:3, :3], T[:3, 3])
        return K

    def __getitem__(self, b) -> "Statics":
        """One problem of a batch."""
        return Statics(*(getattr(self, f)[b] if getattr(self, f) is not None else None
                         for f in ("q", "wrench", "torque", "joint_deflection", "link_deflection",
                                   "equivalent_rotation", "transforms", "pose", "G")))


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
    for i in range(n - 1, -1, -1):                    # link i + 1 in the seed's 1-based count
        jt, rev, c = arm.joints[i], arm.revolute[i], arm.cj[i]
        wk = W[:, i + 1]
        u = wk @ arm.C[i].T                           # eq. 11: (dd, dtheta) of the link end
        Rf, Jf = _rotation_and_jacobian(u[:, 3:])
        RB = arm.RM[i] @ Rf                           # Tx(a) Rx(alpha) F_flex
        pB = arm.pM[i] + u[:, :3] @ arm.RM[i].T
        fJ = _mv(RB, wk[:, :3])
        mB = _mv(RB, wk[:, 3:])
        SpB = skew(pB)
        mJ = _mv(SpB, fJ) + mB                        # wrench just after the joint spring
        tau = mJ[:, 2] if rev else fJ[:, 2]
        dl = c * tau                                  # joint deflection (encoder before spring)
        pJ = np.zeros((B, 3))
        if rev:
            RJ = rot_z(jt.theta + Q[:, i] + dl)
            pJ[:, 2] = jt.d
        else:
            RJ = rot_z(jt.theta)                      # (3, 3), broadcast over the batch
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
            du = dw @ arm.C[i].T                      # eq. 11 is linear in w
            omB = du[..., 3:] @ _T(arm.RM[i] @ Jf)
            dpB = du[..., :3] @ arm.RM[i].T
            # a x b for a stack a (B, n, 3) and one b (B, 3) per problem is a @ skew(b)
            RBt = _T(RB)
            SfJ = skew(fJ)
            dfJ = omB @ SfJ + dw[..., :3] @ RBt
            dmJ = dpB @ SfJ - dfJ @ SpB + omB @ skew(mB) + dw[..., 3:] @ RBt
            dphi = c * (dmJ[..., 2] if rev else dfJ[..., 2])
            dphi[:, i] += 1.0                         # d q_i / d q_i
            RJt = _T(RJ)
            df = dfJ @ RJt
            dm = dmJ @ RJt
            if rev:                                   # omega_J = dphi e_z, p_J fixed
                df = df + dphi[..., None] * _ez_cross(f0)[:, None]
                dm = dm + dphi[..., None] * _ez_cross(RmJ)[:, None] - df @ SpJ
            else:                                     # dp_J = dphi e_z, R_J fixed
                dm = dm - df @ SpJ + dphi[..., None] * _ez_cross(f0)[:, None]
            dW = np.concatenate((df, dm), axis=-1)
    return Statics(q=Q, wrench=W, torque=torque, joint_deflection=delta, link_deflection=U,
                   equivalent_rotation=delta + _along_axis(arm, U), transforms=Tr,
                   pose=_chain(Tr.swapaxes(0, 1)), G=_T(dW) if jacobian else None)


def _chain(Tr):
    """^B T_E = T_{0,1} T_{1,2} ... from the sequence of (stacks of) link transforms."""
    pose = Tr[0]
    for T in Tr[1:]:
        pose = pose @ T
    return pose


def _along_axis(arm: Arm, U):
    """The link end deflection along (prismatic) or about (revolute) the joint axis."""
    return np.where(arm.revolute, np.sum(U[..., 3:] * arm.axis, -1), np.sum(U[..., :3] * arm.axis, -1))


# ---------------------------------------------------------------------------------------------
# The same recursion for one problem, in scalar arithmetic.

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
    return (r00, r01, r02, ca * r10 - sa * r20, ca * r11 - sa * r21, ca * r12 - sa * r22,
            sa * r10 + ca * r20, sa * r11 + ca * r21, sa * r12 + ca * r22)


_EQ11_PATTERN = ((0, 0), (1, 1), (1, 5), (5, 1), (5, 5), (2, 2), (2, 4), (4, 2), (4, 4), (3, 3))


def _joint_constants(arm: Arm, i: int) -> tuple:
    """What _recursion_one needs of joint i, as floats, taken from the arrays of `arm`."""
    C = arm.C[i]
    rest = C.copy()
    for r, k in _EQ11_PATTERN:
        rest[r, k] = 0.0
    assert not rest.any(), "the link compliance is not the eq. 11 pattern"
    jt = arm.joints[i]
    RZ = rot_z(jt.theta)                                   # the fixed rotation of a prismatic joint
    return ((bool(arm.revolute[i]), jt.theta, jt.d, float(arm.cj[i]),
             float(arm.RM[i, 1, 1]), float(arm.RM[i, 2, 1]), float(arm.pM[i, 0]),
             float(RZ[0, 0]), float(RZ[1, 0]))
            + tuple(float(C[r, k]) for r, k in _EQ11_PATTERN))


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
    tangents = []            # d w_i / d q_j for j = n-1, n-2, ..., i (seeded at joint j)
    if full:
        W, rows = [(f0, f1, f2, m0, m1, m2)], []
    for i in range(n - 1, -1, -1):
        (rev, theta, d, c, ca, sa, a, RZc, RZs,
         C00, C11, C15, C51, C55, C22, C24, C42, C44, C33) = arm._constants[i]
        # eq. 11: (dd, dtheta) of the link end, then R_flex and its tangent (Rodrigues)
        u0, u1, u2 = C00 * f0, C11 * f1 + C15 * m2, C22 * f2 + C24 * m1
        t0, t1, t2 = C33 * m0, C42 * f2 + C44 * m1, C51 * f1 + C55 * m2
        tt = t0 * t0 + t1 * t1 + t2 * t2
        ka, kb, kc = _rodrigues_coefficients_1(tt)
        # R_B = Rx(alpha) R_flex, R_flex = I + ka K + kb (t t^T - tt I), K = skew(t)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rx_series(ca, sa, ka, kb, t0, t1, t2, tt)
        p0, p1, p2 = a + u0, ca * u1 - sa * u2, sa * u1 + ca * u2          # p_B
        g0 = r00 * f0 + r01 * f1 + r02 * f2                                # f_J = R_B f
        g1 = r10 * f0 + r11 * f1 + r12 * f2
        g2 = r20 * f0 + r21 * f1 + r22 * f2
        h0 = r00 * m0 + r01 * m1 + r02 * m2                                # m_B = R_B m
        h1 = r10 * m0 + r11 * m1 + r12 * m2
        h2 = r20 * m0 + r21 * m1 + r22 * m2
        n0 = p1 * g2 - p2 * g1 + h0                                        # m_J = p_B x f_J + m_B
        n1 = p2 * g0 - p0 * g2 + h1
        n2 = p0 * g1 - p1 * g0 + h2
        tau = n2 if rev else g2
        dl = c * tau
        if rev:
            phi = theta + q[i] + dl
            cz, sz, pz = math.cos(phi), math.sin(phi), d
        else:
            cz, sz, pz = RZc, RZs, d + q[i] + dl
        F0, F1 = cz * g0 - sz * g1, sz * g0 + cz * g1                      # R_J f_J
        M0, M1 = cz * n0 - sz * n1, sz * n0 + cz * n1                      # R_J m_J
        if jacobian:
            # tangent of R_B: omega_B = Rx(alpha) J_flex dtheta, J_flex = I + kb K + kc (t t^T - tt I)
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = _rx_series(ca, sa, kb, kc, t0, t1, t2, tt)
            out = []
            for df0, df1, df2, dm0, dm1, dm2 in tangents:
                du0, du1, du2 = C00 * df0, C11 * df1 + C15 * dm2, C22 * df2 + C24 * dm1
                dt0, dt1, dt2 = C33 * dm0, C42 * df2 + C44 * dm1, C51 * df1 + C55 * dm2
                o0 = j00 * dt0 + j01 * dt1 + j02 * dt2                     # omega_B
                o1 = j10 * dt0 + j11 * dt1 + j12 * dt2
                o2 = j20 * dt0 + j21 * dt1 + j22 * dt2
                dp0, dp1, dp2 = du0, ca * du1 - sa * du2, sa * du1 + ca * du2
                # d f_J = omega_B x f_J + R_B df
                x0 = o1 * g2 - o2 * g1 + r00 * df0 + r01 * df1 + r02 * df2
                x1 = o2 * g0 - o0 * g2 + r10 * df0 + r11 * df1 + r12 * df2
                x2 = o0 * g1 - o1 * g0 + r20 * df0 + r21 * df1 + r22 * df2
                # d m_J = dp_B x f_J + p_B x d f_J + omega_B x m_B + R_B dm
                y0 = (dp1 * g2 - dp2 * g1 + p1 * x2 - p2 * x1 + o1 * h2 - o2 * h1
                      + r00 * dm0 + r01 * dm1 + r02 * dm2)
                y1 = (dp2 * g0 - dp0 * g2 + p2 * x0 - p0 * x2 + o2 * h0 - o0 * h2
                      + r10 * dm0 + r11 * dm1 + r12 * dm2)
                y2 = (dp0 * g1 - dp1 * g0 + p0 * x1 - p1 * x0 + o0 * h1 - o1 * h0
                      + r20 * dm0 + r21 * dm1 + r22 * dm2)
                dphi = c * (y2 if rev else x2)
                e0, e1 = cz * x0 - sz * x1, sz * x0 + cz * x1              # R_J d f_J
                k0, k1 = cz * y0 - sz * y1, sz * y0 + cz * y1              # R_J d m_J
                if rev:                                                    # omega_J = dphi e_z
                    e0, e1 = e0 - dphi * F1, e1 + dphi * F0
                    out.append((e0, e1, x2, k0 - dphi * M1 - pz * e1, k1 + dphi * M0 + pz * e0, y2))
                else:                                                      # dp_J = dphi e_z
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
            rows.append((tau, dl, (u0, u1, u2, t0, t1, t2),
                         ((cz * r00 - sz * r10, cz * r01 - sz * r11, cz * r02 - sz * r12, cz * p0 - sz * p1),
                          (sz * r00 + cz * r10, sz * r01 + cz * r11, sz * r02 + cz * r12, sz * p0 + cz * p1),
                          (r20, r21, r22, pz + p2), (0.0, 0.0, 0.0, 1.0))))
    G = np.array(tangents[::-1]).T if jacobian else None
    if not full:
        return np.array((f0, f1, f2, m0, m1, m2)), G
    torque, delta, U, Tr = (np.array(x) for x in zip(*rows[::-1]))
    return Statics(q=np.array(q, dtype=float), wrench=np.array(W[::-1]), torque=torque,
                   joint_deflection=delta, link_deflection=U,
                   equivalent_rotation=delta + _along_axis(arm, U), transforms=Tr, pose=_chain(Tr), G=G)


def wrench_recursion_eq19(arm: Arm, q, w_E, jacobian: bool = False) -> Statics:
    """Eq. 19 for one set-point q (n,) and one measured tip wrench ^E w (6,) (the fast path)."""
    return _recursion_one(arm, np.asarray(q, dtype=float), w_E, jacobian, full=True)


def jacobian_G(arm: Arm, q, w_E) -> np.ndarray:
    """G = d(^B K_E ^E w)/dq (sec. 4.2), analytic, with ^E w held constant."""
    return wrench_recursion_eq19(arm, q, w_E, jacobian=True).G


def base_wrench_eq13(arm: Arm, q, w_E) -> np.ndarray:
    """^B w = ^B K_E ^E w."""
    return wrench_recursion_eq19(arm, q, w_E).wrench[0]


# ---------------------------------------------------------------------------------------------
# Sec. 3: the correction problem. e = ^B w_d - ^B w(q), V = e^T P e / 2 (eq. 14).

def weighting_P(force_scale: float, moment_scale: float) -> np.ndarray:
    """P = diag(1/F^2 (x3), 1/M^2 (x3)): makes V dimensionless. The seed's "identity with proper
    units" is force_scale = 1 N, moment_scale = 1 N m."""
    return np.diag([force_scale**-2] * 3 + [moment_scale**-2] * 3)


def lyapunov_V_eq14(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """V = e^T P e / 2 (works on stacks of e)."""
    return 0.5 * np.einsum("...i,ij,...j->...", e, P, e)


OK, STUCK_NULL, STUCK_DESCENT, NOT_CONVERGED = 0, 1, 2, 3
STATUS_TEXT = {
    OK: "converged",
    STUCK_NULL: "stuck: P e in Null(G^T) with e != 0 (the wrench error cannot be reduced)",
    STUCK_DESCENT: "stuck: no step lowers V (a minimum with e != 0, P e in Null(G^T))",
    NOT_CONVERGED: "not converged within the iteration limit (the task may be out of reach of this arm)",
}


@dataclass
class Correction:
    """Result of one set-point correction (SI: rad or m, N, N m)."""
    method: str
    q_initial: np.ndarray
    q_final: np.ndarray
    initial: Statics
    final: Statics
    e_initial: np.ndarray
    e_final: np.ndarray
    V_initial: float
    V_final: float
    iterations: int
    family_dimension: int      # n - rank(G) at the solution: set-points the task leaves free
    choice: str                # which member of the solution family the solver returned


def _joint_scale(arm: Arm, length_scale: float) -> np.ndarray:
    """Joint-space unit of a step: 1 rad for revolute, `length_scale` m for prismatic joints."""
    return np.where(arm.revolute, 1.0, length_scale)


def _null_gradient(G, P, E, tol=1e-12):
    """P e in Null(G^T): |G^T P e| <= tol |G| |P e| (one problem or stacks)."""
    Pe = E @ P
    g = np.einsum("...ij,...i->...j", G, Pe)
    return np.linalg.norm(g, axis=-1) <= tol * np.linalg.norm(G, axis=(-2, -1)) * np.linalg.norm(Pe, axis=-1)


def family_dimension(arm: Arm, G: np.ndarray, P: np.ndarray, length_scale: float = 1.0) -> int:
    """n - rank of the weighted G: how many set-point combinations the task leaves free."""
    A = np.sqrt(np.diag(P))[:, None] * G * _joint_scale(arm, length_scale)[None, :]
    s = np.linalg.svd(A, compute_uv=False)
    return arm.n - (int(np.sum(s > s[0] * 1e-9)) if s[0] > 0 else 0)


def _choice_text(secondary: str, length_scale: float) -> str:
    if secondary == "nearest":
        return ("the solution nearest to the encoder set-points in joint space (|q - q_enc| in rad, "
                f"prismatic joints in units of {length_scale:g} m)")
    return ("where minimum-norm Gauss-Newton steps from the encoder set-points end (each step is "
            "the smallest change that cancels the linearised error; not the nearest solution)")


def solve_default_batch(arm: Arm, Q0, W_E, W_d, P, *, tolerance=1e-12, max_iterations=20,
                        length_scale=1.0, secondary="none", Q_ref=None, q_tolerance=1e-10,
                        max_step=0.5):
    """Gauss-Newton on V for a stack of B problems with the analytic G.

    A step solves P^(1/2) G dq = P^(1/2) e in least squares with the smallest |dq| (joint units:
    rad, prismatic joints in `length_scale` m), so redundant arms and planar tasks (rank G < 6)
    are handled; a step is shortened to at most `max_step` (rad, or length_scale units) per joint,
    and steps that do not lower V are halved. With secondary = "none" the answer is where these
    steps from Q0 end (quadratic convergence where G keeps its rank, linear near a workspace
    boundary such as the seed's stretched arms). With secondary = "nearest" the answer is the
    solution nearest to Q_ref (default Q0), found per problem by `solve_default_one` (its second
    phase, `_nearest_one`, is not batched). Iterations count both phases.
    Returns (Q, E, V, G, iterations, status); status OK, STUCK_NULL, STUCK_DESCENT or
    NOT_CONVERGED per problem.
    """
    Q = np.array(np.atleast_2d(Q0), dtype=float)
    B = Q.shape[0]
    W_E = np.broadcast_to(np.asarray(W_E, dtype=float), (B, 6))
    W_d = np.broadcast_to(np.asarray(W_d, dtype=float), (B, 6))
    if secondary == "nearest":
        Q_ref = Q if Q_ref is None else np.broadcast_to(np.asarray(Q_ref, dtype=float), Q.shape)
        runs = [solve_default_one(arm, Q[b], W_E[b], W_d[b], P, tolerance=tolerance,
                                  max_iterations=max_iterations, length_scale=length_scale,
                                  secondary=secondary, q_ref=Q_ref[b], q_tolerance=q_tolerance,
                                  max_step=max_step) for b in range(B)]
        Q, E, V, G, iterations, status = (np.array(x) for x in zip(*runs))
        return Q, E, V, G, iterations, status
    scale = _joint_scale(arm, length_scale)
    sp = np.sqrt(np.diag(P))
    st = wrench_recursion_batch(arm, Q, W_E, jacobian=True)
    E = W_d - st.wrench[:, 0]
    V = lyapunov_V_eq14(E, P)
    G = st.G
    iterations = np.zeros(B, dtype=int)
    status = np.full(B, OK)
    done = np.zeros(B, dtype=bool)
    for k in range(max_iterations + 1):
        act = np.nonzero(~done & (status == OK))[0]
        fin = V[act] < tolerance
        done[act[fin]] = True
        act = act[~fin]
        if act.size == 0:
            break
        if k == max_iterations:
            status[act] = NOT_CONVERGED
            break
        null = _null_gradient(G[act], P, E[act])
        status[act[null]] = STUCK_NULL
        act = act[~null]
        if act.size == 0:
            break
        Uu, s, Vt = np.linalg.svd(sp[:, None] * G[act] * scale, full_matrices=False)
        keep = s > s[:, :1] * 1e-9
        coef = np.where(keep, np.einsum("bik,bi->bk", Uu, sp * E[act]) / np.where(keep, s, 1.0), 0.0)
        dx = np.einsum("bkj,bk->bj", Vt, coef)
        big = np.abs(dx).max(axis=-1, initial=0.0)
        dx *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        step = np.ones(act.size)
        todo = np.arange(act.size)
        while todo.size:
            idx = act[todo]
            Qn = Q[idx] + (step[todo, None] * dx[todo]) * scale
            stn = wrench_recursion_batch(arm, Qn, W_E[idx], jacobian=True)
            En = W_d[idx] - stn.wrench[:, 0]
            Vn = lyapunov_V_eq14(En, P)
            ok = (Vn < V[idx]) | (Vn < tolerance)
            good = idx[ok]
            Q[good], E[good], V[good], G[good] = Qn[ok], En[ok], Vn[ok], stn.G[ok]
            iterations[good] += 1
            todo = todo[~ok]
            step[todo] *= 0.5
            dead = step[todo] < 1e-8
            status[act[todo[dead]]] = STUCK_DESCENT
            todo = todo[~dead]
    return Q, E, V, G, iterations, status


def solve_default_one(arm: Arm, q0, w_E, w_d, P, *, tolerance=1e-12, max_iterations=20,
                      length_scale=1.0, secondary="none", q_ref=None, q_tolerance=1e-10,
                      max_step=0.5):
    """solve_default_batch for one problem (same steps, stopping rule and stuck detection), on the
    scalar recursion _recursion_one; with secondary = "nearest", `_nearest_one` follows from the
    solution found. Returns (q, e, V, G, iterations, status) without the batch axis.
    """
    q = np.array(q0, dtype=float)
    w_d = np.asarray(w_d, dtype=float)
    scale = _joint_scale(arm, length_scale)
    sp = np.sqrt(np.diag(P))
    wB, G = _recursion_one(arm, q, w_E)
    e = w_d - wB
    V = float(lyapunov_V_eq14(e, P))
    iterations, status = 0, OK
    while V >= tolerance:
        if iterations == max_iterations:
            return q, e, V, G, iterations, NOT_CONVERGED
        if _null_gradient(G, P, e):
            return q, e, V, G, iterations, STUCK_NULL
        Uu, s, Vt = np.linalg.svd(sp[:, None] * G * scale, full_matrices=False)
        keep = s > s[0] * 1e-9
        dx = Vt.T @ np.where(keep, (Uu.T @ (sp * e)) / np.where(keep, s, 1.0), 0.0)
        big = float(np.abs(dx).max(initial=0.0))
        dx = dx * min(1.0, max_step / max(big, 1e-300))
        step = 1.0
        while True:
            qn = q + (step * dx) * scale
            wB, Gn = _recursion_one(arm, qn, w_E)
            en = w_d - wB
            Vn = float(lyapunov_V_eq14(en, P))
            if Vn < V or Vn < tolerance:
                q, e, V, G = qn, en, Vn, Gn
                iterations += 1
                break
            step *= 0.5
            if step < 1e-8:
                return q, e, V, G, iterations, STUCK_DESCENT
    if secondary != "nearest":
        return q, e, V, G, iterations, status
    q_ref = np.array(q0, dtype=float) if q_ref is None else np.asarray(q_ref, dtype=float)
    return _nearest_one(arm, q, e, V, G, w_E, w_d, P, q_ref, scale, tolerance=tolerance,
                        q_tolerance=q_tolerance, max_step=max_step, iterations=iterations,
                        max_iterations=max_iterations)


def _nearest_one(arm: Arm, q, e, V, G, w_E, w_d, P, q_ref, scale, *, tolerance, q_tolerance,
                 max_step, iterations, max_iterations, h=1e-7):
    """Second phase of secondary = "nearest": from a solution, SQP steps to the solution nearest
    q_ref, min |x - x_ref|^2 / 2 subject to c(x) = P^(1/2) e = 0 (x = q / scale).

    Each step is Newton's step on the KKT conditions in the rank-k range of A = dc/dx = U S V^T:
    a Gauss-Newton restoration p_y = -S^-1 U^T c along the range basis Y, and in the null-space
    basis Z the minimiser of the quadratic model with the Lagrangian's Hessian
    H = I + d(A^T mu)/dx (multipliers from x - x_ref + A^T mu = 0; the derivative by forward
    differences of G, n more recursions per step). Z^T H Z is used with its eigenvalues replaced
    by their absolute values (at least 1e-3), so that near a maximum of the distance along the
    solution set the step still goes downhill, at Newton's pace. Stops at V < tolerance with |Z^T (x - x_ref)| <= q_tolerance (first-order
    optimality), NOT_CONVERGED after max_iterations steps of both phases. Quadratic convergence
    near a regular minimum. The earlier first-order version (null-space moves, then Gauss-Newton
    restoration) converged linearly and from set-points away from 0 mostly not at all on the
    seed's stretched-arm examples (docs/statics.md#solvers).
    """
    sp = np.sqrt(np.diag(P))
    n = arm.n
    while True:
        A = -(sp[:, None] * G * scale)
        U, s, Vt = np.linalg.svd(A)
        k = int(np.sum(s > s[0] * 1e-9))
        Y, Z, Uk, Sk = Vt[:k].T, Vt[k:].T, U[:, :k], s[:k]
        d = (q - q_ref) / scale
        if V < tolerance and np.linalg.norm(Z.T @ d) <= q_tolerance:
            return q, e, V, G, iterations, OK
        if iterations == max_iterations:
            return q, e, V, G, iterations, NOT_CONVERGED
        mu = -Uk @ ((Y.T @ d) / Sk)
        base = A.T @ mu
        D = np.empty((n, n))
        for j in range(n):
            qj = q.copy()
            qj[j] += h * scale[j]
            Gj = _recursion_one(arm, qj, w_E)[1]
            D[:, j] = (-(sp[:, None] * Gj * scale).T @ mu - base) / h
        H = np.eye(n) + 0.5 * (D + D.T)
        py = -(Uk.T @ (sp * e)) / Sk
        lam, Q = np.linalg.eigh(Z.T @ H @ Z)
        lam = np.maximum(np.abs(lam), 1e-3)
        pz = -Q @ ((Q.T @ (Z.T @ (d + H @ (Y @ py)))) / lam)
        dx = Y @ py + Z @ pz
        dx = dx * min(1.0, max_step / max(float(np.abs(dx).max(initial=0.0)), 1e-300))
        q = q + dx * scale
        wB, G = _recursion_one(arm, q, w_E)
        e = w_d - wB
        V = float(lyapunov_V_eq14(e, P))
        iterations += 1


def solve_default(arm: Arm, q0, w_E, w_d, P, *, tolerance=1e-12, max_iterations=20,
                  length_scale=1.0, secondary="none", q_ref=None) -> Correction:
    """The default solver (Gauss-Newton, see solve_default_batch) for one problem.

    Raises StuckError instead of returning a point that is not a solution.
    """
    q0 = np.asarray(q0, dtype=float)
    q, e, V, G, it, status = solve_default_one(
        arm, q0, w_E, w_d, P, tolerance=tolerance, max_iterations=max_iterations,
        length_scale=length_scale, secondary=secondary, q_ref=q_ref)
    if status != OK:
        raise StuckError(f"default method {STATUS_TEXT[status]}; V = {V:.3g} after "
                         f"{it} iterations", q, V, it)
    return _finish("default", arm, q0, q, w_E, w_d, P, it, length_scale,
                   _choice_text(secondary, length_scale))


def solve_seed(arm: Arm, q0, w_E, w_d, P, *, tolerance=1e-6, max_iterations=100000,
               max_step=math.radians(1.0), length_scale=1.0) -> Correction:
    """The seed's discrete algorithm: q_{n+1} = q_n + T lambda_n S_n G_n^T P e_n.

    T lambda_n = (g^T S g) / ((G S g)^T P (G S g)), g = G^T P e, is the exact minimiser of the
    linearised V along S_n g (Das, Slotine & Sheridan). S_n = sigma_n I (joint units as in
    solve_default) with sigma_n <= 1 chosen so that no joint moves more than `max_step` rad
    (prismatic: max_step * length_scale m) in one iteration. Stops at V < tolerance; raises
    StuckError when q' = 0 with e != 0 (P e in Null(G^T)), when V stops decreasing (relative
    decrease below 1e-9 per step: a minimum with e != 0), or after `max_iterations`.
    """
    q0 = np.asarray(q0, dtype=float)
    w_d = np.asarray(w_d, dtype=float)
    scale = _joint_scale(arm, length_scale)
    q = q0.copy()
    V_prev = math.inf
    for it in range(max_iterations + 1):
        st = wrench_recursion_eq19(arm, q, w_E, jacobian=True)
        e = w_d - st.wrench[0]
        V = float(lyapunov_V_eq14(e, P))
        if V < tolerance:
            return _finish("seed", arm, q0, q, w_E, w_d, P, it, length_scale,
                           "where the seed's steepest descent from the encoder set-points ends")
        if it == max_iterations:
            raise StuckError(f"seed method {STATUS_TEXT[NOT_CONVERGED]}; V = {V:.3g} after {it} "
                             "iterations", q, V, it)
        if _null_gradient(st.G[None], P, e[None])[0]:
            raise StuckError(f"seed method {STATUS_TEXT[STUCK_NULL]}; V = {V:.3g}", q, V, it)
        if it > 0 and V_prev - V <= 1e-9 * V_prev:
            raise StuckError(f"seed method {STATUS_TEXT[STUCK_DESCENT]}; V = {V:.3g} after {it} "
                             "iterations", q, V, it)
        V_prev = V
        g = st.G.T @ (P @ e)
        Sg = g * scale**2
        GSg = st.G @ Sg
        dq = (float(g @ Sg) / float(GSg @ P @ GSg)) * Sg
        big = float(np.max(np.abs(dq) / scale))
        if big > max_step:
            dq *= max_step / big
        q = q + dq
    raise AssertionError("unreachable")


def _finish(method, arm, q0, q, w_E, w_d, P, iterations, length_scale, choice) -> Correction:
    ini = wrench_recursion_eq19(arm, q0, w_E, jacobian=True)
    fin = wrench_recursion_eq19(arm, q, w_E, jacobian=True)
    e0, e1 = w_d - ini.wrench[0], w_d - fin.wrench[0]
    return Correction(method=method, q_initial=q0, q_final=q, initial=ini, final=fin,
                      e_initial=e0, e_final=e1, V_initial=float(lyapunov_V_eq14(e0, P)),
                      V_final=float(lyapunov_V_eq14(e1, P)), iterations=iterations,
                      family_dimension=family_dimension(arm, fin.G, P, length_scale), choice=choice)


def correct(arm: Arm, q0, w_E, w_d, P, method="default", **kw) -> Correction:
    """Corrected set-points for ^B w_d under ^E w, by `method` ("default" or "seed")."""
    if method == "default":
        return solve_default(arm, q0, w_E, w_d, P, **kw)
    if method == "seed":
        return solve_seed(arm, q0, w_E, w_d, P, **kw)
    raise ValueError(f"unknown method {method!r}")


# ---------------------------------------------------------------------------------------------
# Arms from configs and correction tables.

def solver_options(cfg, method: str | None = None) -> tuple[str, dict]:
    """(method, keyword arguments of correct()) from a dh_arm config's [solver] section."""
    s = cfg.solver
    method = method or s.method
    if method == "seed":
        return method, dict(tolerance=s.seed_tolerance, max_iterations=s.seed_max_iterations,
                            max_step=s.seed_max_step, length_scale=s.length_scale)
    return method, dict(tolerance=s.tolerance, max_iterations=s.max_iterations,
                        length_scale=s.length_scale, secondary=s.secondary)


def correct_config(cfg, method: str | None = None, q0=None) -> Correction:
    """Correct the set-points of a dh_arm config (q0 overrides the configured set-points)."""
    arm = Arm.from_config(cfg)
    q0 = np.array([j.setpoint for j in cfg.joint]) if q0 is None else np.asarray(q0, dtype=float)
    method, kw = solver_options(cfg, method)
    P = weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    return correct(arm, q0, np.array(cfg.load.wrench), np.array(cfg.task.wrench), P, method, **kw)


@dataclass
class ScheduleCorrection:
    """Corrected set-points along a schedule: t [s], q_nominal and q_corrected (N, n) in the joint
    units (rad for revolute, m for prismatic joints, see `units`)."""
    t: np.ndarray
    q_nominal: np.ndarray
    q_corrected: np.ndarray
    V: np.ndarray
    iterations: np.ndarray
    units: tuple


def dh_joint_corrections(cfg) -> ScheduleCorrection:
    """Default-method corrections at every sample of the config's [schedule] / [[waypoint]]s.

    Set-points and wrenches are interpolated linearly between waypoints on the schedule's
    sample grid; all samples are solved at once (batched Gauss-Newton). Raises StuckError naming
    the first sample without a solution.
    """
    if "schedule" not in cfg:
        raise ValueError("the config has no [schedule]")
    arm = Arm.from_config(cfg)
    wps = cfg.waypoint
    tw = np.array([w.time for w in wps])
    dt = cfg.schedule.sample_period
    t = time_grid(tw[-1], dt, start=tw[0])

    def interp(key):
        vals = np.array([w[key] for w in wps])
        return np.stack([np.interp(t, tw, vals[:, j]) for j in range(vals.shape[1])], axis=1)

    Qn, WE, WD = interp("setpoint"), interp("wrench"), interp("wrench_desired")
    _, kw = solver_options(cfg, "default")
    P = weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    Q, E, V, G, it, status = solve_default_batch(arm, Qn, WE, WD, P, **kw)
    bad = np.nonzero(status != OK)[0]
    if bad.size:
        k = bad[0]
        raise StuckError(f"schedule sample t = {t[k]:g} s: {STATUS_TEXT[status[k]]}; V = {V[k]:.3g}",
                         Q[k], float(V[k]), int(it[k]))
    units = tuple("rad" if r else "m" for r in arm.revolute)
    return ScheduleCorrection(t=t, q_nominal=Qn, q_corrected=Q, V=V, iterations=it, units=units)


def rack_arm_as_dh(cfg, length: float | None = None, drive: bool = True) -> Arm:
    """The rack arm of a rack_arm config as a DH chain: a prismatic joint along the rack (z_0 is
    the travel), then the beam along x_1, bending in the travel direction (EJ_y = E w t^3/12).

    The joint compliance is the drive's ([drive] compliance, 0 if absent). Out-of-plane
    bending and torsion are taken rigid: the tip load lies in the travel plane.
    """
    sec = beam_section(cfg.beam)
    c = cfg.drive.compliance if (drive and "drive" in cfg) else 0.0
    L = sec.length if length is None else length
    return Arm((Joint(PRISMATIC, a=L, alpha=0.0, d=0.0, theta=0.0, compliance=c, EA=sec.EA, EJy=sec.EI,
                      EJz=math.inf, GJo=math.inf),))


def rack_tip_wrench(F, M) -> np.ndarray:
    """^E w (N, 6) of a tip force F along the travel and a tip moment M that bends the tip the
    same way as a positive F (so the deflection is F l^3/3EI + M l^2/2EI)."""
    F = np.atleast_1d(np.asarray(F, dtype=float))
    W = np.zeros(F.shape + (6,))
    W[..., 2] = F
    W[..., 4] = -np.asarray(M, dtype=float)
    return W


def rack_base_correction(cfg):
    """Static correction of the lambda-output position reference of a rack_arm config.

    Returns (t [s], dx_b [m]) on the cfg.loop.sample_period grid from 0 to cfg.task.end_time.
    The loop holds the estimated output y^ = x_b(encoder) + w(lambda l) at its reference; the
    tip then sits at that reference + c_d F + w(l) - w(lambda l), where w is the static beam
    deflection under the task's tip force and moment ramps and c_d the drive compliance between
    encoder and carriage. dx_b cancels that: dx_b = -(c_d F + w(l) - w(lambda l)). Under static
    conditions a shift of the reference moves the base by the same amount, so dx_b is the base
    set-point correction. Computed with the recursive compliance model (eq. 11, 19).
    """
    t = loop_grid(cfg)
    F, M = task_loads(cfg.task, t)
    W = rack_tip_wrench(F, M)
    tip = wrench_recursion_batch(rack_arm_as_dh(cfg), np.zeros((t.size, 1)), W).pose[:, 2, 3]
    lam = cfg.loop["lambda"]
    L = cfg.beam.length
    if lam > 0:
        # the wrench at the section lambda l, carried there along the undeformed beam
        Wc = W.copy()
        Wc[:, 3:] += np.cross(np.array([(1.0 - lam) * L, 0.0, 0.0]), W[:, :3])
        out = wrench_recursion_batch(rack_arm_as_dh(cfg, lam * L, drive=False), np.zeros((t.size, 1)),
                                     Wc).pose[:, 2, 3]
    else:
        out = np.zeros_like(t)
    return t, -(tip - out)
