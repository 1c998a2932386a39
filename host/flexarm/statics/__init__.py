"""Quasi-static compliance of serial arms and force-error correction (Bicchi & Melchiorri 1990).

The arm is a chain of joints with lumped compliance and slender links with distributed
compliance, described by standard Denavit-Hartenberg parameters (frame i sits at the distal end
of link i):  T_{i-1,i} = Rz(theta_i + q_i + delta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) F_i  for a
revolute joint (d_i + q_i + delta_i for a prismatic one). q_i is the encoder set-point, delta_i
the joint deflection (the encoders sit before the joint spring), F_i the elastic displacement of
the link end. The flexible part of link i is the beam of length a_i along x_i, clamped after the
joint and the rigid offset d_i; its compliance is the paper's eq. 11 in frame i.

The paper's eq. 22-23 mix two DH conventions (R of eq. 22 is Craig's Rx(alpha) Rz(q), P of
eq. 23 is the standard convention's link vector); here both follow the standard convention.

Starting from the wrench ^E w measured in the end-effector frame (= frame n), the recursion
w_{i-1} = K_i w_i (eq. 19) gives the wrench at every joint, the joint torques, the deflections,
the deformed pose and ^B w = ^B K_E ^E w (eq. 12, 18, 20). The Jacobian G = d(^B w)/dq is
propagated analytically (forward mode) through the same recursion, including the dependence of
every deflection on q (the paper's sec. 4.2 keeps only dK_kin/dq; that approximation is off by
the compliance-times-load terms and does not match finite differences).

Units: SI everywhere (m, rad, N, N m); wrenches are 6-vectors (f, m) about the frame origin.

One concern per module: `so3` (rotations, skew, the wrench transform), `compliance` (eq. 11),
`arm` (joints and links), `recursion` (eq. 19 on a stack of problems, with G), `scalar` (the same
for one problem in float arithmetic), `solvers` (Gauss-Newton, nearest solution, steepest
descent), `adapters` (configs, schedules, the rack arm as a DH chain). The public names are
importable from `flexarm.statics` itself.
"""

from __future__ import annotations

from .adapters import (
    ScheduleCorrection,
    correct_config,
    dh_joint_corrections,
    rack_arm_as_dh,
    rack_base_correction,
    rack_tip_wrench,
    solver_options,
)
from .arm import PRISMATIC, REVOLUTE, Arm, Joint
from .compliance import link_compliance
from .recursion import Statics, wrench_recursion_batch
from .scalar import base_wrench, jacobian_G, wrench_recursion
from .so3 import rot_x, rot_z, rotation_flex, rotation_vector, skew, wrench_transform
from .solvers import (
    NOT_CONVERGED,
    OK,
    STATUS_TEXT,
    STUCK_DESCENT,
    STUCK_NULL,
    Correction,
    StuckError,
    correct,
    family_dimension,
    lyapunov_V,
    solve_bicchi,
    solve_default,
    solve_default_batch,
    solve_default_one,
    weighting_P,
)

__all__ = [
    "REVOLUTE",
    "PRISMATIC",
    "Joint",
    "Arm",
    "Statics",
    "StuckError",
    "skew",
    "rot_z",
    "rot_x",
    "rotation_flex",
    "rotation_vector",
    "wrench_transform",
    "link_compliance",
    "wrench_recursion_batch",
    "wrench_recursion",
    "jacobian_G",
    "base_wrench",
    "weighting_P",
    "lyapunov_V",
    "OK",
    "STUCK_NULL",
    "STUCK_DESCENT",
    "NOT_CONVERGED",
    "STATUS_TEXT",
    "Correction",
    "family_dimension",
    "solve_default_batch",
    "solve_default_one",
    "solve_default",
    "solve_bicchi",
    "correct",
    "solver_options",
    "correct_config",
    "ScheduleCorrection",
    "dh_joint_corrections",
    "rack_arm_as_dh",
    "rack_tip_wrench",
    "rack_base_correction",
]
