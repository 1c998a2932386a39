"""The serial arm: joints and links in standard Denavit-Hartenberg form, with compliances."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .compliance import link_compliance
from .scalar import joint_constants
from .so3 import rot_x, rot_z

__all__ = ["REVOLUTE", "PRISMATIC", "Joint", "Arm"]

REVOLUTE = "revolute"
PRISMATIC = "prismatic"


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
        self.C = np.stack([link_compliance(j.a, j.EA, j.EJy, j.EJz, j.GJo) for j in self.joints])
        self.RM = np.stack([rot_x(j.alpha) for j in self.joints])  # Tx(a) Rx(alpha)
        self.pM = np.array([[j.a, 0.0, 0.0] for j in self.joints])
        # joint axis z_{i-1} seen in the undeformed frame i
        self.axis = np.array([[0.0, math.sin(j.alpha), math.cos(j.alpha)] for j in self.joints])
        self.cj = np.array([j.compliance for j in self.joints])
        self._constants = tuple(joint_constants(self, i) for i in range(self.n))

    @classmethod
    def from_config(cls, cfg) -> Arm:
        """Arm of a `dh_arm` config."""
        return cls(
            tuple(
                Joint(
                    j.type,
                    j.a,
                    j.alpha,
                    j.d,
                    j.theta,
                    j.compliance,
                    j.axial_stiffness,
                    j.bending_stiffness_y,
                    j.bending_stiffness_z,
                    j.torsional_stiffness,
                )
                for j in cfg.joint
            )
        )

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
