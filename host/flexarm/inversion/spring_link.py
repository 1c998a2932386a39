"""Model 1, De Luca, Lucibello & Ulivi's case study: one link in two rigid parts joined by a torsional spring.

q = [q1 (motor hub angle), q2 (spring angle)], torque u at the hub (eq. 8). Output (eq. 9)
y = q1 + p(lambda) q2, the linearised angle from the hub to the point at fraction lambda of the
distal part. Derived from the geometry (angle to a point lambda*l2 along part 2):
p(lambda) = lambda l2 / (l1 + lambda l2). (The paper prints lambda l1 in one place; with
l1 = l2 both agree, and only the l2 form makes lambda0 = b l1 / (c l2) come out.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import general, integrate, profiles

__all__ = [
    "SpringLink",
    "output_weight",
    "inversion_torque",
    "lambda0",
    "zero_dynamics",
    "unobservable_dynamics",
    "zero_dynamics_eigenvalues",
    "rigid_torque",
    "SpringLinkRun",
    "simulate",
    "task_from_config",
    "pd_gains",
    "SpringLinkAngle",
]


@dataclass(frozen=True)
class SpringLink:
    """Parameters of eq. 8 (SI): part i has length l_i, mass m_i, centre of mass at l_ci and
    inertia I_i about it; f1 hub friction, k and f2 spring stiffness and damping; lam the output."""

    l1: float
    l2: float
    lc1: float
    lc2: float
    m1: float
    m2: float
    I1: float
    I2: float
    f1: float
    f2: float
    k: float
    lam: float = 0.0

    # Coefficients of eq. 8 ------------------------------------------------------------------
    @property
    def a(self):
        return self.I1 + self.m1 * self.lc1**2 + self.I2 + self.m2 * (self.l1**2 + self.lc2**2)

    @property
    def b(self):
        return self.I2 + self.m2 * self.lc2**2

    @property
    def c(self):
        return self.m2 * self.l1 * self.lc2

    @property
    def p(self):
        return output_weight(self.l1, self.l2, self.lam)

    def with_lambda(self, lam):
        return SpringLink(**{**self.__dict__, "lam": float(lam)})

    # The general-form interface --------------------------------------------------------------
    def inertia(self, q):
        """B(q) of eq. 8."""
        cq = np.cos(q[1])
        return np.array([[self.a + 2 * self.c * cq, self.b + self.c * cq], [self.b + self.c * cq, self.b]])

    def bias(self, q, qd):
        """n(q, q') of eq. 8: Coriolis/centrifugal c1, c2, spring and frictions."""
        s = np.sin(q[1])
        c1 = -self.c * (qd[1] ** 2 + 2 * qd[0] * qd[1]) * s
        c2 = self.c * qd[0] ** 2 * s
        return np.array([c1 + self.f1 * qd[0], c2 + self.k * q[1] + self.f2 * qd[1]])

    def input_matrix(self, q):
        return np.array([[1.0], [0.0]])

    def output(self, q):
        return np.array([q[0] + self.p * q[1]])

    def output_jacobian(self, q):
        return np.array([[1.0, self.p]])

    def output_curvature(self, q, qd):
        return np.zeros(1)

    @classmethod
    def from_config(cls, cfg, lam=None):
        ln, j = cfg.link, cfg.joint
        return cls(
            ln.l1,
            ln.l2,
            ln.lc1,
            ln.lc2,
            ln.m1,
            ln.m2,
            ln.I1,
            ln.I2,
            j.motor_friction,
            j.spring_damping,
            j.spring_stiffness,
            float(cfg.loop["lambda"] if lam is None else lam),
        )


def output_weight(l1, l2, lam):
    """p(lambda) of eq. 9."""
    return lam * l2 / (l1 + lam * l2)


def inversion_torque(arm, q, qd, v):
    """Eq. 10 written out: u* = c1 + f1 q1' + [v + (d12 + p d22)(c2 + k q2 + f2 q2')] / (d11 + p d12)."""
    D = np.linalg.inv(arm.inertia(q))
    n = arm.bias(q, qd)
    return n[0] + (v + (D[0, 1] + arm.p * D[1, 1]) * n[1]) / (D[0, 0] + arm.p * D[0, 1])


def lambda0(arm):
    """lambda0 = b l1 / (c l2) = (I2 + m2 lc2^2) / (m2 l2 lc2): the zero dynamics is
    asymptotically stable for 0 <= lambda < lambda0."""
    return arm.b * arm.l1 / (arm.c * arm.l2)


def zero_dynamics(arm, q2, q2d):
    """q2'' of the zero dynamics (y = y' = v = 0):
    -(c p^2 q2'^2 sin q2 + k q2 + f2 q2') / (b - p (b + c cos q2))."""
    p = arm.p
    den = arm.b - p * (arm.b + arm.c * np.cos(q2))
    return -(arm.c * p**2 * q2d**2 * np.sin(q2) + arm.k * q2 + arm.f2 * q2d) / den


def unobservable_dynamics(arm, q2, q2d, yd, v):
    """Second row of eq. 7 for model 1: q2'' = -(b12 v + c2 + k q2 + f2 q2') / (b22 - p b12),
    with q1' = y' - p q2' inside c2."""
    p = arm.p
    b12 = arm.b + arm.c * np.cos(q2)
    q1d = yd - p * q2d
    c2 = arm.c * q1d**2 * np.sin(q2)
    return -(b12 * v + c2 + arm.k * q2 + arm.f2 * q2d) / (arm.b - p * b12)


def zero_dynamics_eigenvalues(arm):
    """Eigenvalues of the zero dynamics linearised at q2 = q2' = 0."""
    den = arm.b - arm.p * (arm.b + arm.c)
    return np.roots([den, arm.f2, arm.k])


def rigid_torque(arm, qdd, qd):
    """Torque the arm would need if it were rigid (q2 = 0): (a + 2c) q1'' + f1 q1'."""
    return (arm.a + 2 * arm.c) * qdd + arm.f1 * qd


# ---------------------------------------------------------------------------------------------
# Generators and closed loop on De Luca's task.


@dataclass
class SpringLinkRun:
    """One simulation of model 1: grid, coordinates, torque and the desired profile."""

    t: np.ndarray
    q: np.ndarray  # (T, 2)
    qd: np.ndarray  # (T, 2)
    u: np.ndarray  # (T,)
    y_des: np.ndarray
    lam: float
    lambda0: float
    mode: str
    diverged_at: float | None

    def output(self, arm, lam):
        return self.q[:, 0] + output_weight(arm.l1, arm.l2, lam) * self.q[:, 1]


def simulate(arm, task, mode="closed", method="rk2", step=1e-3, kp=0.0, kd=0.0, bound=1e3):
    """Run the full-order (eq. 2-3), reduced-order (eq. 5) generator or the closed loop (eq. 6-7).

    task: dict(start, duration, accel, end_time). The arm starts at rest, matched to the profile.
    Stops (NaN after) when |state| or |u| exceeds `bound`.
    """
    t = np.arange(0.0, task["end_time"] + 0.5 * step, step)

    def des(tt):
        return profiles.bang_bang(tt, task["start"], task["duration"], task["accel"])

    if mode == "reduced":
        free = np.array([False, True])

        def rhs(tt, x):
            y_, yd_, ydd_ = des(tt)
            qadd, u, q, qd = general.reduced_order_rhs(arm, x[:1], x[1:], y_, yd_, ydd_, free)
            return np.r_[x[1], qadd], np.r_[u, q, qd]

        x0 = np.zeros(2)
    else:

        def rhs(tt, x):
            y_, yd_, ydd_ = des(tt)
            q, qd = x[:2], x[2:]
            if mode == "full":
                qdd, u = general.full_order_rhs(arm, q, qd, ydd_)
            else:
                qdd, u = general.closed_loop_rhs(arm, q, qd, y_, yd_, ydd_, kp, kd)
            return np.r_[qd, qdd], np.r_[u, q, qd]

        x0 = np.zeros(4)

    if method == "rk2":
        _X, AUX = integrate.rk2(rhs, x0, t, bound=bound)
    else:
        _X, AUX = integrate.reference(rhs, x0, t, profiles.bang_bang_breakpoints(task["start"], task["duration"]))
    bad = ~np.isfinite(AUX[:, 0]) | (np.abs(AUX[:, 0]) > bound) | np.any(np.abs(AUX[:, 1:]) > bound, axis=1)
    diverged = float(t[np.argmax(bad)]) if bad.any() else None
    return SpringLinkRun(t, AUX[:, 1:3], AUX[:, 3:5], AUX[:, 0], des(t)[0], arm.lam, lambda0(arm), mode, diverged)


def task_from_config(cfg):
    k = cfg.task
    return dict(start=k.start, duration=k.duration, accel=k.accel, end_time=k.end_time)


def pd_gains(natural_frequency, damping_ratio):
    """Kp, Kd of e'' + Kd e' + Kp e = 0 with poles of the given natural frequency and damping."""
    return natural_frequency**2, 2 * damping_ratio * natural_frequency


class SpringLinkAngle(SpringLink):
    """Model 1 with the exact angle to the point P (Fig. 3) as output instead of eq. 9's
    linearisation: y = q1 + atan(lam l2 sin q2 / (l1 + lam l2 cos q2)). Its Jacobian depends on
    q2, so the inversion law needs the curvature term J' q' of eq. 1."""

    def _g(self, q2):
        """g(q2) = atan2(r sin q2, l1 + r cos q2) and its first two derivatives, r = lam l2."""
        r, l1 = self.lam * self.l2, self.l1
        den = l1**2 + r**2 + 2 * l1 * r * np.cos(q2)
        g1 = r * (r + l1 * np.cos(q2)) / den
        g2 = r * l1 * (r**2 - l1**2) * np.sin(q2) / den**2
        return np.arctan2(r * np.sin(q2), l1 + r * np.cos(q2)), g1, g2

    def output(self, q):
        return np.array([q[0] + self._g(q[1])[0]])

    def output_jacobian(self, q):
        return np.array([[1.0, self._g(q[1])[1]]])

    def output_curvature(self, q, qd):
        return np.array([self._g(q[1])[2] * qd[1] ** 2])

    def with_lambda(self, lam):
        return SpringLinkAngle(**{**self.__dict__, "lam": float(lam)})
