"""Finite-element time-domain plant of Sasaki & Inooka's arm (eq. 1-6), with sensors.

Model
-----
The beam of eq. (1) is cut into N Hermite cubic Euler-Bernoulli elements (consistent mass,
Kelvin-Voigt damping C = c K because the internal damping acts on the strain), with the payload's
M_p and J_p lumped at the tip node and the tip force F and moment M applied there (eq. 4, 5).
Everything is nondimensional inside (length l, mass rho A l, time T0 = sqrt(rho A l^4/EI); see
`flexarm.modes.scales`); inputs and outputs are SI.

Two drives of the base (`input`):

* ``"voltage"``: eq. (6). The generalized coordinates are the absolute nodal displacements and
  slopes; the root slope is held at zero by the carriage and the root displacement *is* the
  carriage, with the reflected mass J_bar = M_0 + J_m1/r_1^2 + J_m2/r_2^2 and the damping
  c_s + eps_1/r_1^2 + eps_2/r_2^2. The motor pushes the carriage with K_tau i / r_1 and
  (R + L d/dt) i = u - K_b v_b / r_1; with L = 0 the current is algebraic and the back-EMF is the
  positive damping K_tau K_b / (R r_1^2) (the paper prints it with the wrong sign). With L > 0 the
  armature current is a state. The commanded voltage is clipped at +/- the supply.
* ``"base_motion"``: the base displacement is prescribed. The state is the nodal deflection
  relative to the base, a "momentum" velocity (below) and the base position; the input is the
  base *velocity*, held constant over each control step. So a base displacement history given at
  the control instants is followed by linear interpolation (first-order hold on displacement =
  zero-order hold on velocity): the base reaches each sample exactly, its acceleration is a train
  of impulses at the instants. The impulses are handled exactly: with consistent mass the
  quantity M_ff v_f + M_fb v_b (v_f the absolute nodal velocities) does not jump, so the state
  uses pi = v_f + M_ff^-1 M_fb v_b, which is continuous.

Both are linear time-invariant, discretised exactly with a zero-order hold on the inputs
(matrix exponential of the augmented matrix [[A, B], [0, 0]]), composed over `substeps` sub-steps
per control step. The state is modal: coordinates of the undamped FE modes (M-orthonormal), the
position part scaled by max(omega_k, 1). There c K is diagonal and the top modes' huge
Kelvin-Voigt decay rates stay out of the slow motion; in nodal coordinates the exponential lost
the rigid-body motion for stiff beams or many elements. Up to 100 elements results agree with
20 elements to ~3e-7 (tip) and ~6e-6 (root strain); beyond that double precision gives out.

The root strain is the elastic part E = EI W''(0) of the root moment R, which Kelvin-Voigt ties
to it by E + c dE/dt = R: with c > 0, E is one more state, driven by the root moment recovered
from the first element's equilibrium (a static split of R lost c times the input rates and
was 2e-3 off the exact model near the strain's antiresonance; the state is 6e-5 off).

Outputs (SI), at a sample instant and for the input held from it:
tip (absolute W_b + W(l)), tip_slope, base, base_velocity, tip_velocity, tip_acceleration,
point (absolute displacement at the fraction lambda of the length), root_strain
(thickness/2 * W''(0): the elastic curvature, see below), root_force and root_moment (what the beam exerts on the carriage: -EI(1+c d/dt)W'''(0)
and EI(1+c d/dt)W''(0), equal to F and F l + M in statics), wrist_force and wrist_moment (what
the payload exerts on the beam tip, F - M_p a_tip and M - J_p (d^2/dt^2) slope_tip: the reading
of a force/torque sensor between beam and payload), current (NaN with base-motion input).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .modes import BeamScales, scales

__all__ = [
    "INPUTS",
    "OUTPUTS",
    "hermite_stiffness",
    "hermite_mass",
    "hermite_shape",
    "assemble_beam",
    "displacement_row",
    "Drive",
    "drive_from_config",
    "RigDrive",
    "RIG_INPUTS",
    "RIG_OUTPUTS",
    "Plant",
    "Result",
    "Stepper",
    "Sensors",
]

INPUTS = ("voltage", "base_motion")
OUTPUTS = (
    "tip",
    "tip_slope",
    "base",
    "base_velocity",
    "tip_velocity",
    "tip_acceleration",
    "point",
    "root_strain",
    "root_force",
    "root_moment",
    "wrist_force",
    "wrist_moment",
    "current",
)


# ---------------------------------------------------------------------------------------------
# Element matrices and assembly (nondimensional: EI = rho A = 1, beam length 1).


def hermite_stiffness(h: float) -> np.ndarray:
    """Bending stiffness of one Hermite cubic element of length h, DOFs (w1, th1, w2, th2)."""
    return (
        np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
        / h**3
    )


def hermite_mass(h: float) -> np.ndarray:
    """Consistent mass of one Hermite cubic element of length h."""
    return (
        np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
        * h
        / 420.0
    )


def hermite_shape(xi, h: float) -> np.ndarray:
    """Hermite shape functions at local coordinate xi in [0, 1]: shape (..., 4)."""
    xi = np.asarray(xi, dtype=float)
    return np.stack(
        [1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)], axis=-1
    )


def assemble_beam(n: int, mu: float, j: float):
    """Free-free beam (2n + 2 DOFs w0, th0, ..., wn, thn) with the payload at node n: (M, K)."""
    h = 1.0 / n
    dofs = 2 * np.arange(n)[:, None] + np.arange(4)[None, :]  # (n, 4) element DOFs
    rows = np.repeat(dofs, 4, axis=1).ravel()
    cols = np.tile(dofs, (1, 4)).ravel()
    size = 2 * n + 2
    K = np.zeros((size, size))
    M = np.zeros((size, size))
    np.add.at(K, (rows, cols), np.tile(hermite_stiffness(h).ravel(), n))
    np.add.at(M, (rows, cols), np.tile(hermite_mass(h).ravel(), n))
    M[2 * n, 2 * n] += mu
    M[2 * n + 1, 2 * n + 1] += j
    return M, K


def displacement_row(n: int, fraction: float) -> np.ndarray:
    """Row over the 2n + 2 free-free DOFs that interpolates the displacement at x = fraction."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    h = 1.0 / n
    e = min(int(fraction * n), n - 1)
    row = np.zeros(2 * n + 2)
    row[2 * e : 2 * e + 4] = hermite_shape(fraction * n - e, h)
    return row


# ---------------------------------------------------------------------------------------------
# State-space model.


@dataclass(frozen=True)
class Drive:
    """Carriage and motor groups (SI) that enter eq. (6)."""

    carriage_damping: float  # c_s + eps_1/r_1^2 + eps_2/r_2^2 [N s/m]
    force_per_amp: float  # K_tau / r_1 [N/A]
    emf_per_speed: float  # K_b / r_1 [V s/m]
    resistance: float  # R [ohm]
    inductance: float  # L [H]
    supply: float  # [V]
    pinion_radius: float  # r_1 [m]


def drive_from_config(cfg) -> Drive:
    m, c = cfg.motor, cfg.carriage
    return Drive(
        carriage_damping=c.rack_damping + m.rotor_friction / c.pinion_radius**2 + m.shaft_friction / m.shaft_radius**2,
        force_per_amp=m.torque_constant / c.pinion_radius,
        emf_per_speed=m.back_emf_constant / c.pinion_radius,
        resistance=m.resistance,
        inductance=m.inductance,
        supply=m.supply_voltage,
        pinion_radius=c.pinion_radius,
    )


@dataclass(frozen=True)
class RigDrive:
    """How the drive of a rig plant differs from eq. (6)'s rigid one (`flexarm.rig` builds these
    from a config; docs/rig.md).

    With `motor_mass` > 0 the motor is a body of its own: its reflected inertia J_m1/r_1^2 +
    J_m2/r_2^2 [kg] and viscous friction `motor_damping` eps_1/r_1^2 + eps_2/r_2^2 [N s/m] sit on
    a motor coordinate x_m = r_1 theta_m (the encoder's travel), the carriage keeps M_0 and
    `rack_damping` c_s, and the two are joined by the drive's spring `stiffness` [N/m] and
    `damping` [N s/m] while `engaged` (teeth in contact; not engaged: apart in the dead band).
    With `motor_mass` = 0 the motor is lumped into the carriage as in eq. (6).
    `current_drive`: the drive holds the armature current (at its limit): the current is the
    input and the back-EMF no longer damps the motion (with L > 0 the current state is held).
    """

    motor_mass: float = 0.0
    motor_damping: float = 0.0
    rack_damping: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    engaged: bool = True
    current_drive: bool = False


#: Inputs of a rig plant, in this order: the drive (volts, or amps with current_drive), the tip
#: force [N] and moment [N m], a force on the carriage [N] (friction) and a force pair [N] that
#: pushes the carriage forward and the motor back (the spring's offset in the dead band).
RIG_INPUTS = ("drive", "tip_force", "tip_moment", "carriage_force", "drive_pair")
#: Outputs only a rig plant has: the motor's travel x_m = r_1 theta_m (what the encoder counts)
#: and velocity, and the drive's deflection x_m - x_b and its rate.
RIG_OUTPUTS = ("motor", "motor_velocity", "drive_deflection", "drive_deflection_rate")


class Plant:
    """Continuous-time FE model x' = A x + B w (nondimensional), w = [drive, F, M].

    drive is the armature voltage (``input="voltage"``) or the base velocity (``"base_motion"``).
    Build with `Plant.from_config`; `simulate` runs a whole input history, `stepper` gives the
    step-by-step object of the SIL plant node. With `rig` (a `RigDrive`, voltage input only) w
    has the five inputs of RIG_INPUTS and the outputs include RIG_OUTPUTS.
    """

    def __init__(
        self,
        s: BeamScales,
        drive: Drive,
        elements: int,
        input: str = "voltage",
        substeps: int = 1,
        fraction: float = 1.0,
        saturate: bool = True,
        rig: RigDrive | None = None,
    ):
        if input not in INPUTS:
            raise ValueError(f"input must be one of {INPUTS}, not {input!r}")
        if elements < 1 or substeps < 1:
            raise ValueError("elements and substeps must be >= 1")
        if rig is not None and input != "voltage":
            raise ValueError("a rig drive needs the voltage input")
        self.rig = rig
        self.body = rig is not None and rig.motor_mass > 0  # the motor is a body of its own
        self._nw = 3 if rig is None else len(RIG_INPUTS)
        self.scales, self.drive, self.input = s, drive, input
        self.elements, self.substeps, self.fraction, self.saturate = elements, substeps, fraction, saturate
        n = elements
        Mf, Kf = assemble_beam(n, s.mu, s.j)
        self._Mfull, self._Kfull = Mf, Kf
        tip_w, tip_th = 2 * n, 2 * n + 1
        self._vscale = s.length / s.T0  # m/s per unit velocity
        self._iscale = s.force / drive.force_per_amp  # the current whose motor force is one unit
        self._uscale = drive.resistance * self._iscale
        base_motion = input == "base_motion"
        # root slope held by the carriage; with base motion the root displacement is prescribed too
        act = np.arange(2, 2 * n + 2) if base_motion else np.r_[0, 2 : 2 * n + 2]
        self._act = act
        na = len(act)
        nb = na  # beam (and carriage) DOFs; with a motor body it is the last coordinate, na - 1
        M = Mf[np.ix_(act, act)].copy()
        K = Kf[np.ix_(act, act)].copy()
        self.has_current = input == "voltage" and drive.inductance > 0
        c_carriage = 0.0  # damping on the carriage DOF (nondim)
        c_motor = 0.0  # ... and on the motor body
        emf_damping = 0.0 if self.has_current else drive.force_per_amp * drive.emf_per_speed / drive.resistance
        if rig is not None and rig.current_drive:
            emf_damping = 0.0  # the drive holds the current whatever the speed
        if not base_motion and not self.body:
            M[0, 0] += s.m0
            c = drive.carriage_damping
            if not self.has_current:
                c += emf_damping
            c_carriage = c * s.T0 / s.mass
        elif self.body:
            assert rig is not None
            M[0, 0] += s.m0 - rig.motor_mass / s.mass  # the carriage's M_0 alone
            c_carriage = rig.rack_damping * s.T0 / s.mass
            c_motor = (rig.motor_damping + emf_damping) * s.T0 / s.mass
        self.M, self.K = M, K
        # Undamped modes of the FE model, M-orthonormal. The state is modal: the Kelvin-Voigt
        # damping c K is diagonal there, and a matrix exponential of the modal system stays
        # accurate where the nodal one (entries ~ c K / M ~ 1/h^4) loses the slow motion.
        lam, Phi = sla.eigh(K, M)
        lam = np.clip(lam, 0.0, None)
        if not base_motion:
            lam[0] = 0.0  # rigid-body mode of the free carriage
        if self.body:
            # the motor body: one more coordinate, uncoupled in M and K (its rigid mode); the
            # drive's spring couples it below, so c K stays diagonal in these modes
            assert rig is not None
            mm = rig.motor_mass / s.mass
            na += 1
            M = np.pad(M, ((0, 1), (0, 1)))
            M[nb, nb] = mm
            self.M, self.K = M, np.pad(K, ((0, 1), (0, 1)))
            lam = np.r_[lam, 0.0]
            Phi = np.pad(Phi, ((0, 1), (0, 1)))
            Phi[nb, nb] = 1.0 / np.sqrt(mm)
        self._lam, self._Phi = lam, Phi
        self._nb = nb
        om = np.sqrt(lam)
        S = np.maximum(om, 1.0)  # modal position state xi = S eta
        self._S = S
        loc = {dof: i for i, dof in enumerate(act)}
        nw = self._nw
        Bq = np.zeros((na, nw))
        Bq[loc[tip_w], 1] = 1.0
        Bq[loc[tip_th], 2] = 1.0
        # state: [xi (na), psi (na), x_b or current (if any), elastic root moment (if c > 0)]
        ix = 2 * na  # index of x_b or of the current
        self.has_filter = s.eta_c > 0
        nx = 2 * na + (1 if base_motion or self.has_current else 0) + (1 if self.has_filter else 0)
        self._ix = ix
        X, P = slice(0, na), slice(na, 2 * na)
        phi0 = Phi[0]  # carriage row (voltage) of the modal matrix
        phim = Phi[nb] if self.body else phi0  # where the motor's force acts: its body, or the carriage
        # modal rates: eta' = Ez z + Ew w; modal forces g = Gz z + Gw w (Phi^T f)
        Ez = np.zeros((na, nx))
        Ez[:, P] = np.eye(na)
        Ew = np.zeros((na, nw))
        Gz = np.zeros((na, nx))
        Gw = Phi.T @ Bq
        A = np.zeros((nx, nx))
        B = np.zeros((nx, nw))
        if base_motion:
            r = np.zeros(na)
            r[0::2] = 1.0  # rigid translation of the free DOFs
            gamma = Phi.T @ (M @ r + Mf[act, 0])  # Phi^T M_ff (r + G): modal participation
            Ew[:, 0] = -gamma  # eta' = psi - gamma v
            self._G = Phi @ (Phi.T @ Mf[act, 0])  # M_ff^-1 M_fb
            B[ix, 0] = 1.0  # x_b' = v
        elif self.has_current:
            tau_e = drive.inductance / drive.resistance / s.T0
            kb = drive.emf_per_speed * self._vscale / self._uscale
            Gz[:, ix] = phim  # motor force on the carriage DOF (or the motor body)
            if rig is None or not rig.current_drive:  # a held current has no dynamics
                A[ix, P] = -kb / tau_e * phim  # tau_e i' = u - i - kb v_motor
                A[ix, ix] = -1.0 / tau_e
                B[ix, 0] = 1.0 / tau_e
        else:
            Gw[:, 0] = phim  # algebraic current: force = u (scaled), or the held current
        if rig is not None:
            Gw[:, 3] = phi0  # a force on the carriage
            Gw[:, 4] = phi0 - phim  # the pair: carriage forward, motor back (0 for a rigid drive)
        eta_z = np.zeros((na, nx))
        eta_z[:, X] = np.diag(1.0 / S)
        Dcs = c_carriage * np.outer(phi0, phi0) if not base_motion else np.zeros((na, na))
        Kc = None  # the drive's spring in modal coordinates (motor body, engaged)
        if self.body:
            assert rig is not None
            dvec = phim - phi0  # x_m - x_b per modal coordinate
            Dcs = Dcs + c_motor * np.outer(phim, phim)
            if rig.engaged:
                to_k = s.length**3 / s.EI  # N/m -> nondimensional stiffness
                Dcs = Dcs + rig.damping * s.T0 / s.mass * np.outer(dvec, dvec)
                Kc = rig.stiffness * to_k * np.outer(dvec, dvec)
        self._Kc = Kc
        D = s.eta_c * np.diag(lam) + Dcs
        # psi' = g - Lambda eta - D eta'
        Pz = Gz - lam[:, None] * eta_z - D @ Ez
        if Kc is not None:
            Pz = Pz - Kc @ eta_z
        Pw = Gw - D @ Ew
        A[X] = S[:, None] * Ez
        B[X] = S[:, None] * Ew
        A[P] = Pz
        B[P] = Pw
        self.A, self.B = A, B
        self._nx, self._na = nx, na
        # maps to nodal quantities over the active DOFs (nondimensional)
        maps = {
            "q": (Phi @ eta_z, np.zeros((na, nw))),  # displacement (relative in base motion)
            "qdot": (Phi @ Ez, Phi @ Ew),  # its rate
            "acc": (Phi @ Pz, Phi @ Pw),  # absolute acceleration
            "vel": (Phi @ Ez[:, :], np.zeros((na, nw))),  # absolute velocity (voltage)
        }
        if base_motion:
            vz = np.zeros((na, nx))
            vz[:, P] = Phi  # v_f = pi - G v
            maps["vel"] = (vz, -self._G[:, None] * np.array([1.0, 0.0, 0.0]))
        self._build_outputs(maps, tip_w, tip_th)

    @classmethod
    def from_config(
        cls,
        cfg,
        input: str = "voltage",
        elements: int | None = None,
        substeps: int | None = None,
        fraction: float | None = None,
        saturate: bool = True,
        rig: RigDrive | None = None,
    ):
        """Plant of a rack_arm config; `elements`, `substeps`, `fraction` override cfg.plant/cfg.loop."""
        return cls(
            scales(cfg),
            drive_from_config(cfg),
            elements=cfg.plant.elements if elements is None else elements,
            input=input,
            substeps=cfg.plant.substeps if substeps is None else substeps,
            fraction=cfg.loop["lambda"] if fraction is None else fraction,
            saturate=saturate,
            rig=rig,
        )

    # --- outputs ---------------------------------------------------------------------------------
    def _build_outputs(self, maps, tip_w, tip_th):
        s, n, nx = self.scales, self.elements, self._nx
        act = self._act
        base_motion = self.input == "base_motion"

        nw, nb = self._nw, self._nb

        def full(name):
            """Map of `name` over the full free-free DOF vector (inactive DOFs at zero; a motor
            body is no DOF of the beam)."""
            z, w = maps[name]
            fz = np.zeros((2 * n + 2, nx))
            fw = np.zeros((2 * n + 2, nw))
            fz[act] = z[:nb]
            fw[act] = w[:nb]
            return fz, fw

        rel, _ = full("q")  # relative (base motion) or absolute (voltage) coords
        relv_z, relv_w = full("qdot")
        absv_z, absv_w = full("vel")
        acc_z, acc_w = full("acc")  # the root's acceleration is zero in base motion
        absq = rel.copy()
        if base_motion:
            absq[0::2, self._ix] += 1.0  # + x_b on every displacement DOF
            absv_w[0, 0] = 1.0  # the root moves at the commanded velocity
        self._absq = absq
        Mr, Kr = self._Mfull[:2], self._Kfull[:2]  # root rows (w0, th0): first element only
        eta = s.eta_c
        # internal forces the carriage applies to the beam at the root (nondimensional);
        # K and C see only deformation, so relative coordinates serve for them
        Rz = Mr @ acc_z + eta * Kr @ relv_z + Kr @ rel
        Rw = Mr @ acc_w + eta * Kr @ relv_w
        L, F0, Mo = s.length, s.force, s.force * s.length
        v0, a0 = self._vscale, s.length / s.T0**2
        pt = displacement_row(n, self.fraction)
        C = {}
        D = {}
        C["tip"] = absq[tip_w] * L
        D["tip"] = np.zeros(nw)
        C["tip_slope"] = absq[tip_th]
        D["tip_slope"] = np.zeros(nw)
        C["base"] = absq[0] * L
        D["base"] = np.zeros(nw)
        C["point"] = pt @ absq * L
        D["point"] = np.zeros(nw)
        C["base_velocity"] = absv_z[0] * v0
        D["base_velocity"] = absv_w[0] * v0
        C["tip_velocity"] = absv_z[tip_w] * v0
        D["tip_velocity"] = absv_w[tip_w] * v0
        C["tip_acceleration"] = acc_z[tip_w] * a0
        D["tip_acceleration"] = acc_w[tip_w] * a0
        C["root_force"] = -Rz[0] * F0
        D["root_force"] = -Rw[0] * F0
        C["root_moment"] = -Rz[1] * Mo
        D["root_moment"] = -Rw[1] * Mo
        # Root strain: the elastic part E of the root moment R obeys E + c dE/dt = R (Kelvin-Voigt).
        # With c > 0 it is a state, e' = (R - e)/eta. In base motion R also holds an impulse
        # k v' (k: root-moment row times the nodal accelerations per unit base acceleration), so
        # the state is e - (k/eta) v, which stays continuous.
        da = np.zeros(2 * n + 2)
        if base_motion:
            da[0] = 1.0
            da[act] = -self._G
        k_imp = Mr[1] @ da
        strain = -s.half_thickness / L
        if self.has_filter:
            f = nx - 1
            e_f = np.eye(nx)[f]
            self.A[f] = (Rz[1] - e_f) / eta
            self.B[f] = Rw[1] / eta
            C["root_strain"] = e_f * strain
            D["root_strain"] = np.zeros(nw)
            if base_motion:
                self.B[f, 0] -= k_imp / eta**2
                D["root_strain"] = np.array([k_imp / eta, 0.0, 0.0]) * strain
        else:
            C["root_strain"] = Rz[1] * strain
            D["root_strain"] = Rw[1] * strain
        e_F, e_M = np.eye(nw)[1], np.eye(nw)[2]
        C["wrist_force"] = -s.mu * acc_z[tip_w] * F0
        D["wrist_force"] = (e_F - s.mu * acc_w[tip_w]) * F0
        C["wrist_moment"] = -s.j * acc_z[tip_th] * Mo
        D["wrist_moment"] = (e_M - s.j * acc_w[tip_th]) * Mo
        # the motor's travel and velocity (nondimensional rows): its body's coordinate, or the carriage's
        motor_qz = maps["q"][0][nb] if self.body else absq[0]
        motor_vz = maps["vel"][0][nb] if self.body else absv_z[0]
        if self.input == "voltage":
            if self.has_current:
                C["current"] = np.eye(nx)[self._ix] * self._iscale
                D["current"] = np.zeros(nw)
            elif self.rig is not None and self.rig.current_drive:  # the held current is the input
                C["current"] = np.zeros(nx)
                D["current"] = np.eye(nw)[0] * self._iscale
            else:  # i = (u - K_b v_m / r_1) / R, in scaled units i = u - kb v
                kb = self.drive.emf_per_speed * v0 / self._uscale
                C["current"] = -kb * motor_vz * self._iscale
                D["current"] = np.eye(nw)[0] * self._iscale
        if self.rig is not None:
            C["motor"], D["motor"] = motor_qz * L, np.zeros(nw)
            C["motor_velocity"], D["motor_velocity"] = motor_vz * v0, np.zeros(nw)
            # the deflection as one row (not the difference of two travels of ~0.1 m)
            C["drive_deflection"] = (motor_qz - absq[0]) * L
            C["drive_deflection_rate"] = (motor_vz - absv_z[0]) * v0
            D["drive_deflection"], D["drive_deflection_rate"] = np.zeros(nw), np.zeros(nw)
        self._names = tuple(k for k in OUTPUTS + RIG_OUTPUTS if k in C)
        self.C = np.array([C[k] for k in self._names])
        self.D = np.array([D[k] for k in self._names])
        # Feedthrough of the base acceleration (base-motion input only). With the velocity held
        # over each step the acceleration is zero at the sample instants (impulses between
        # them), so the time-domain outputs leave it out; the frequency response needs it.
        # Absolute nodal accelerations per unit base acceleration: 1 at the root, -G elsewhere.
        self._Dacc = np.zeros(len(self._names))
        if base_motion:
            extra = {
                "tip_acceleration": da[tip_w] * a0,
                "root_force": -(Mr[0] @ da) * F0,
                "root_moment": -(Mr[1] @ da) * Mo,
                "wrist_force": -s.mu * da[tip_w] * F0,
                "wrist_moment": -s.j * da[tip_th] * Mo,
            }
            if not self.has_filter:  # with the filter state the impulse is in the state
                extra["root_strain"] = k_imp * strain
            for k, v in extra.items():
                self._Dacc[self._names.index(k)] = v

    @property
    def output_names(self) -> tuple:
        """Names of the outputs, in the order of the rows of C and D."""
        return self._names

    def energy(self, states):
        """Mechanical energy [J] of states (kinetic of beam, payload and carriage + strain).

        Not defined with base-motion input (the base's kinetic energy is prescribed there)."""
        if self.input != "voltage":
            raise ValueError("energy is defined for the voltage-driven plant")
        z = np.asarray(states)
        na = self._na
        eta = z[..., :na] / self._S
        psi = z[..., na : 2 * na]
        e = 0.5 * np.sum(psi**2, axis=-1) + 0.5 * np.sum(self._lam * eta**2, axis=-1)
        if self._Kc is not None:  # the drive's spring (engaged, no dead band offset)
            e = e + 0.5 * np.einsum("...i,ij,...j->...", eta, self._Kc, eta)
        return e * self.scales.force * self.scales.length

    def displacement_at(self, states, fraction: float):
        """Absolute displacement [m] at `fraction` of the length (0 base, 1 tip) from states
        (one state, or the rows of `Result.states`)."""
        row = displacement_row(self.elements, fraction) @ self._absq * self.scales.length
        return np.asarray(states) @ row

    # --- inputs ----------------------------------------------------------------------------------
    def _scale_inputs(self, drive, F, M):
        """SI inputs -> nondimensional w (..., 3); drive is volts or base velocity (m/s). A rig
        plant's w has its two extra inputs (RIG_INPUTS) at zero, its drive in amps with
        current_drive."""
        s = self.scales
        drive = np.asarray(drive, dtype=float)
        if self.rig is not None and self.rig.current_drive:
            d = drive / self._iscale
        elif self.input == "voltage":
            if self.saturate:
                drive = np.clip(drive, -self.drive.supply, self.drive.supply)
            d = drive / self._uscale
        else:
            d = drive / self._vscale
        cols = [d, np.asarray(F, float) / s.force, np.asarray(M, float) / (s.force * s.length)]
        if self.rig is not None:
            cols += [np.zeros(()), np.zeros(())]
        return np.stack(np.broadcast_arrays(*cols), axis=-1)

    def input_scale(self) -> np.ndarray:
        """Nondimensional input per SI unit of each input (no supply clip): w = input_scale() * w_SI."""
        s = self.scales
        first = 1.0 / (self._iscale if self.rig is not None and self.rig.current_drive else self._uscale)
        if self.input == "base_motion":
            first = 1.0 / self._vscale
        per = [first, 1.0 / s.force, 1.0 / (s.force * s.length)]
        if self.rig is not None:
            per += [1.0 / s.force, 1.0 / s.force]
        return np.array(per)

    # --- analysis ------------------------------------------------------------------------------
    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies [rad/s], ascending; the rigid-body mode is left out (a
        motor body apart from the carriage in the dead band is a second one)."""
        if self.body:
            lam = np.diag(self._lam) if self._Kc is None else np.diag(self._lam) + self._Kc
            lam = np.clip(sla.eigvalsh(lam), 0.0, None)[1 if self._Kc is not None else 2 :]
            return np.sqrt(lam) / self.scales.T0
        lam = self._lam[1:] if self.input == "voltage" else self._lam
        return np.sqrt(lam) / self.scales.T0

    def modes(self, count: int):
        """FE modes: (omega [rad/s], nodal deflection shapes at x = 0, h, ..., 1 [1/sqrt(kg)],
        root curvature per mode [1/(m^2 sqrt(kg))], recovered from the root equilibrium)."""
        if self.body:
            raise ValueError("modes() describes the beam on a rigid drive")
        s, n = self.scales, self.elements
        lam, vec = self._lam, self._Phi
        first = 1 if self.input == "voltage" else 0
        lam, vec = lam[first : first + count], vec[:, first : first + count]
        full = np.zeros((2 * n + 2, count))
        full[self._act] = vec
        # curvature recovery per mode: W''(0) = -(K_th0 - lam M_th0) phi
        curv = -(self._Kfull[1] @ full - lam * (self._Mfull[1] @ full))
        sign = np.sign(full[2 * n])
        norm = np.sqrt(s.mass)
        return (np.sqrt(lam) / s.T0, (full[0::2] * sign).T / norm, curv * sign / norm / s.length**2)

    def static(self, F: float = 0.0, M: float = 0.0) -> dict:
        """Static outputs with the base held (base-motion plant): tip, tip_slope, root loads."""
        if self.input != "base_motion":
            raise ValueError("statics need a held base: build the plant with input='base_motion'")
        s, n = self.scales, self.elements
        f = np.zeros(self._na)
        f[-2] = F / s.force
        f[-1] = M / (s.force * s.length)
        q = np.linalg.solve(self.K, f)
        full = np.zeros(2 * n + 2)
        full[self._act] = q
        R = self._Kfull[:2] @ full
        return {
            "tip": full[2 * n] * s.length,
            "tip_slope": full[2 * n + 1],
            "root_force": -R[0] * s.force,
            "root_moment": -R[1] * s.force * s.length,
            "root_strain": -R[1] * s.half_thickness / s.length,
        }

    def frequency_response(self, s) -> dict:
        """Continuous-time transfer functions C (sI - A)^-1 B + D at complex s [1/s], SI.

        Returns {output: array s.shape + (3,)}, columns per volt (or per metre of base
        displacement for base-motion input), per newton of tip force, per newton-metre of moment.
        """
        sc = self.scales
        s = np.asarray(s, dtype=complex)
        flat = s.reshape(-1) * sc.T0
        eye = np.eye(self._nx)
        X = np.stack([np.linalg.solve(z * eye - self.A, self.B) for z in flat])  # (ns, nx, 3)
        H = np.einsum("oi,nic->noc", self.C, X) + self.D[None]
        if self.input == "voltage":
            H = H * self.input_scale()
        else:
            per = np.array([1.0 / self._vscale, 1.0 / sc.force, 1.0 / (sc.force * sc.length)])
            H[..., 0] += self._Dacc[None, :] * flat[:, None]  # base acceleration = alpha * v
            H = H * per
            H[..., 0] *= s.reshape(-1)[:, None]  # per metre of base displacement
        return {name: H[:, i].reshape(s.shape + (3,)) for i, name in enumerate(self._names)}

    # --- discretisation --------------------------------------------------------------------------
    def discretize(self, dt: float):
        """Exact zero-order-hold matrices (Ad, Bd) for one control step dt [s] made of
        `substeps` matrix-exponential sub-steps: x_{k+1} = Ad x_k + Bd w_k (nondimensional)."""
        if not dt > 0:
            raise ValueError("dt must be > 0")
        Phi, Gam = self.substep_matrices(dt)
        Ad, Bd = Phi, Gam
        for _ in range(self.substeps - 1):
            Ad, Bd = Phi @ Ad, Phi @ Bd + Gam
        return Ad, Bd

    def substep_matrices(self, dt: float):
        """The exact zero-order-hold matrices of one sub-step, dt / substeps [s] (nondimensional)."""
        if not dt > 0:
            raise ValueError("dt must be > 0")
        nx, nw = self._nx, self._nw
        h = dt / self.substeps / self.scales.T0
        aug = np.zeros((nx + nw, nx + nw))
        aug[:nx, :nx] = self.A * h
        aug[:nx, nx:] = self.B * h
        E = sla.expm(aug)
        return E[:nx, :nx], E[:nx, nx:]

    def initial_state(self, base: float = 0.0) -> np.ndarray:
        """At rest, undeformed, with the carriage at `base` [m]."""
        x = np.zeros(self._nx)
        if self.input == "voltage":
            full = np.zeros(2 * self.elements + 2)
            full[0::2] = base / self.scales.length  # every absolute displacement DOF
            q = full[self._act]
            if self.body:  # the motor with the carriage, the drive's spring relaxed
                q = np.r_[q, base / self.scales.length]
            x[: self._na] = self._S * (self._Phi.T @ (self.M @ q))
        else:
            x[self._ix] = base / self.scales.length
        return x

    def simulate(self, t, u, F=None, M=None, x0=None) -> Result:
        """Response on the uniform grid t [s] to the input samples u (volts, or base displacement
        [m] for base-motion input, followed linearly between samples), tip force F [N] and
        moment M [N m] held over each step (zero-order hold). Outputs at t[k] with the inputs of
        step k; returns a `Result`."""
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError("t must be a 1-D grid with at least two samples")
        dt = t[1] - t[0]
        if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0):
            raise ValueError("t must be uniform")
        u = np.broadcast_to(np.asarray(u, dtype=float), t.shape)
        F = np.zeros_like(t) if F is None else np.broadcast_to(np.asarray(F, float), t.shape)
        M = np.zeros_like(t) if M is None else np.broadcast_to(np.asarray(M, float), t.shape)
        if self.input == "base_motion":
            drive = np.r_[np.diff(u) / dt, 0.0]
            x = self.initial_state(u[0]) if x0 is None else np.array(x0, float)
        else:
            drive = u
            x = self.initial_state() if x0 is None else np.array(x0, float)
        w = self._scale_inputs(drive, F, M)
        Ad, Bd = self.discretize(dt)
        forced = w @ Bd.T
        X = np.empty((len(t), self._nx))
        for k in range(len(t)):
            X[k] = x
            x = Ad @ x + forced[k]
        Y = X @ self.C.T + w @ self.D.T
        return Result(t, {name: Y[:, i] for i, name in enumerate(self._names)}, X, x)

    def stepper(self, dt: float, base: float = 0.0) -> Stepper:
        """Step-by-step plant for the SIL node, control step dt [s]."""
        return Stepper(self, dt, base)


class Result:
    """Output histories of `Plant.simulate`: r.tip, r["root_strain"], r.names; r.states (nondim)."""

    def __init__(self, t, outputs: dict, states, final_state):
        self.t, self.outputs, self.states, self.final_state = t, outputs, states, final_state

    @property
    def names(self):
        return tuple(self.outputs)

    def __getitem__(self, name):
        return self.outputs[name]

    def __contains__(self, name):
        return name in self.outputs

    def __getattr__(self, name):
        try:
            return self.__dict__["outputs"][name]
        except KeyError:
            raise AttributeError(name) from None


class Stepper:
    """The plant advanced one control step at a time, state kept inside.

    `step(u, F, M)` applies the command u (volts, or the base position [m] to reach at the end of
    the step) and the tip loads for one step and returns the outputs at the end of the step, with
    that input still held (the values a sensor reads just before the next command).
    """

    def __init__(self, plant: Plant, dt: float, base: float = 0.0):
        self.plant, self.dt = plant, dt
        self.Ad, self.Bd = plant.discretize(dt)
        self.x = plant.initial_state(base)
        self.t = 0.0
        self.steps = 0

    def base(self) -> float:
        """Current base position [m]."""
        return float(self.plant.C[self.plant._names.index("base")] @ self.x)

    def reset(self, base: float = 0.0) -> None:
        """Back to rest, undeformed, carriage at `base` [m], t = 0."""
        self.x = self.plant.initial_state(base)
        self.t = 0.0
        self.steps = 0

    def _outputs(self, w) -> dict:
        p = self.plant
        y = p.C @ self.x + p.D @ w
        out = {name: float(y[i]) for i, name in enumerate(p._names)}
        if "current" not in out:
            out["current"] = float("nan")
        return out

    def outputs(self) -> dict:
        """Outputs at the present instant with zero input held (at rest: all zero but the base)."""
        return self._outputs(np.zeros(self.plant._nw))

    def step(self, u: float, F: float = 0.0, M: float = 0.0) -> dict:
        p = self.plant
        drive = (u - self.base()) / self.dt if p.input == "base_motion" else u
        w = p._scale_inputs(drive, F, M)
        self.x = self.Ad @ self.x + self.Bd @ w
        self.steps += 1
        self.t = self.steps * self.dt
        return self._outputs(w)


# ---------------------------------------------------------------------------------------------
# Sensors.


class Sensors:
    """Sensor models of the SIL plant node, seeded so that every run is repeatable.

    * encoder on the pinion: `encoder_cpr` counts per revolution (after quadrature), rounded to
      the nearest count (the zero sits mid-count); base = counts * 2 pi r_1 / cpr.
    * root strain gauge: strain + N(0, strain_noise).
    * wrist force/torque sensor: wrist_force + N(0, force_noise), wrist_moment + N(0, moment_noise).
    * armature current: passed through without noise (NaN with base-motion input).
    """

    def __init__(self, cfg):
        sc = cfg.sensors
        self.cpr = sc.encoder_cpr
        self.count_length = 2 * np.pi * cfg.carriage.pinion_radius / sc.encoder_cpr  # m per count
        self.strain_noise, self.force_noise, self.moment_noise = sc.strain_noise, sc.force_noise, sc.moment_noise
        self.rng = np.random.default_rng(sc.seed)

    def read(self, out) -> dict:
        """Sensor readings from plant outputs (scalars from a `Stepper`, or arrays of a `Result`)."""
        base = np.asarray(out["base"], dtype=float)
        counts = np.rint(base / self.count_length).astype(np.int64)
        shape = base.shape
        g = self.rng.standard_normal((3,) + shape)
        rd = {
            "encoder_counts": counts,
            "base": counts * self.count_length,
            "root_strain": np.asarray(out["root_strain"]) + self.strain_noise * g[0],
            "wrist_force": np.asarray(out["wrist_force"]) + self.force_noise * g[1],
            "wrist_moment": np.asarray(out["wrist_moment"]) + self.moment_noise * g[2],
            "current": np.asarray(out["current"]) if "current" in out else np.full(shape, np.nan),
        }
        if shape == ():
            rd = {k: (int(v) if k == "encoder_counts" else float(v)) for k, v in rd.items()}
        return rd
