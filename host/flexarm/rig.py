"""The real rig's effects in the finite-element plant, and its step-by-step reference.

The tables and the firmware's model assume the linear arm of eq. (1)-(6); a real rig adds
(each off by default, each a config field a truth may override; docs/rig.md):

* carriage Coulomb friction F_c with stiction F_s >= F_c (``[rig] coulomb_friction``,
  ``static_friction_ratio``), beside the viscous c_s;
* the drive's armature current limit (``[rig] current_limited``, at ``motor.current_limit``);
* a compliant drive with backlash (``[drive] compliance``, ``damping``, ``backlash``): the motor
  a body of its own (reflected inertia and friction) on the drive's spring, the encoder on it;
* sensor scale and offset errors, SENSORS latency and (real-time runs) frame jitter.

Discretisation
--------------
The linear part stays exact: zero-order hold through the matrix exponential, per sub-step
h = T / ``plant.substeps`` when a nonlinear effect is on (one matrix for the whole step
otherwise, as without effects). The nonlinear forces enter as inputs *held over each
sub-step*, chosen at its start from the state:

* current limit, L = 0: i = (u - K_b v_m / r_1) / R at the start; if |i| > I_max the sub-step
  runs the current-driven system (force K_tau I_max sign(i) / r_1, no back-EMF damping: the
  drive holds the current), else the voltage-driven one. Both are exact; only the switching
  instant is quantised to a sub-step, where the two forces are equal, so the error is
  O(h^2) per switch. With L > 0 the current state is clamped to +/- I_max and held while
  the voltage would drive it further.
* backlash and compliance: with deflection d = x_m - x_b the spring acts when |d| > b/2 and the
  contact force k (d -/+ b/2) + c d' pushes (teeth cannot pull); the engaged system has the
  spring k and damper c in its matrices and the offset -/+ k b/2 as a held force pair, the
  system in the dead band has neither.
* friction, an exact-stick scheme on the sub-step's own velocity response. With the other
  inputs held, the carriage velocity at the end of the sub-step is affine in a friction force
  f held over it: v(h) = v_free + g f, g = c_v Gamma e_f > 0 (the driving-point response of
  the exact ZOH; checked > 0 when the plant is built). Coulomb's law with stiction imposed at
  the end of the sub-step (an implicit, Moreau-type time step),
      v(h) = 0 and |f| <= F_lim,   or   v(h) != 0 and f = -F_c sign(v(h)),
  has exactly one solution because g > 0: with f* = -v_free / g (the force that stops the
  carriage within the sub-step), stick (f = f*) when |f*| <= F_lim, else slip with
  f = -F_c sign(v_free) (then v(h) has the sign of v_free, as the law asks). F_lim is F_s
  while the carriage is stuck (breakaway) and F_c while it slides (it comes to rest when
  Coulomb friction alone can stop it within the sub-step). A stuck carriage ends every
  sub-step at zero velocity: under steady forces it does not move at all (no creep, unlike a
  velocity band of Karnopp's model); breakaway happens at the first sub-step whose start
  sees more than F_s.

The outputs of a step are read at its end with the last sub-step's inputs held (what a sensor
samples just before the next command), as the linear plant's are.

`RigStepper` is the reference of the C stepper (firmware/sil/plant_step.c): the same sub-steps,
decisions and sensor models; `tests/host/test_sil_fast_node.py` ties the two.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass

import numpy as np

from . import plant as fe
from .config import ConfigError

__all__ = [
    "Effects",
    "effects",
    "rig_drive",
    "Mode",
    "RigStepper",
    "PLAN_MAGIC",
    "PLAN_VERSION",
    "PLAN_INTS",
    "PLAN_DOUBLES",
    "SYSTEMS",
    "OUTPUTS",
]

#: Outputs of the stepper, in the order of its y: the six the SIL node reports and reads, and
#: the motor-side travel the encoder counts (the carriage's with a rigid drive).
OUTPUTS = ("tip", "base", "point", "root_strain", "wrist_force", "wrist_moment", "motor")
PLAN_MAGIC, PLAN_VERSION = b"FAPL", 1
#: The systems a stepper switches between, (current-driven, in the dead band), in plan order.
SYSTEMS = ((False, False), (True, False), (False, True), (True, True))
PLAN_INTS = (
    "n",
    "nout",
    "nsys",
    "substeps",
    "linear",
    "friction",
    "current_limit",
    "backlash",
    "current_index",
    "latency",
    "buffered",
    "stuck",
    "last_sys",
    "k",
    "nloads",
    "nnoise",
)
PLAN_DOUBLES = (
    "supply",
    "resistance",
    "emf",
    "current_limit",
    "current_scale",
    "coulomb",
    "static",
    "stiffness",
    "drive_damping",
    "half_backlash",
    "count_length",
    "strain_noise",
    "force_noise",
    "moment_noise",
    "encoder_gain",
    "strain_gain",
    "strain_offset",
    "force_offset",
    "moment_offset",
)


@dataclass(frozen=True)
class Effects:
    """The rig's effects of a config, SI (each off at its default)."""

    coulomb: float = 0.0  # F_c [N]
    static: float = 0.0  # F_s = ratio F_c [N]
    current_limit: float = math.inf  # [A]; inf: the drive delivers any current
    stiffness: float = math.inf  # the drive's spring [N/m]; inf: a rigid drive
    drive_damping: float = 0.0  # [N s/m]
    backlash: float = 0.0  # total dead band [m]
    encoder_gain: float = 1.0  # 1 + encoder_scale_error
    strain_gain: float = 1.0  # 1 + strain_gain_error
    strain_offset: float = 0.0
    force_offset: float = 0.0  # [N]
    moment_offset: float = 0.0  # [N m]
    latency: int = 0  # steps
    jitter: float = 0.0  # [s]

    @property
    def friction(self) -> bool:
        return self.coulomb > 0

    @property
    def limits_current(self) -> bool:
        return math.isfinite(self.current_limit)

    @property
    def compliant(self) -> bool:
        return math.isfinite(self.stiffness)

    @property
    def nonlinear(self) -> bool:
        """An effect the exact ZOH cannot hold: the plant steps sub-step by sub-step."""
        return self.friction or self.limits_current or self.backlash > 0

    def active(self) -> dict:
        """The effects that are on, by name (for reports)."""
        off = Effects()
        return {k: getattr(self, k) for k in self.__dataclass_fields__ if getattr(self, k) != getattr(off, k)}


def effects(cfg) -> Effects:
    """The effects a rack_arm config asks for ([rig], [drive], motor.current_limit)."""
    rig = cfg.rig if "rig" in cfg else None
    drive = cfg.drive if "drive" in cfg else None
    kw: dict = {}
    if rig is not None:
        kw.update(
            coulomb=rig.coulomb_friction,
            static=rig.static_friction_ratio * rig.coulomb_friction,
            encoder_gain=1.0 + rig.encoder_scale_error,
            strain_gain=1.0 + rig.strain_gain_error,
            strain_offset=rig.strain_offset,
            force_offset=rig.force_offset,
            moment_offset=rig.moment_offset,
            latency=rig.latency_steps,
            jitter=rig.jitter,
        )
        if rig.current_limited:
            kw["current_limit"] = cfg.motor.current_limit
    if drive is not None and drive.compliance > 0:
        kw.update(stiffness=1.0 / drive.compliance, drive_damping=drive.damping, backlash=drive.backlash)
    return Effects(**kw)


def rig_drive(cfg, eff: Effects, engaged: bool = True, current_drive: bool = False) -> fe.RigDrive:
    """The plant's drive for one of the systems the stepper switches between."""
    m, c = cfg.motor, cfg.carriage
    body = eff.compliant
    return fe.RigDrive(
        motor_mass=(m.rotor_inertia / c.pinion_radius**2 + m.shaft_inertia / m.shaft_radius**2) if body else 0.0,
        motor_damping=m.rotor_friction / c.pinion_radius**2 + m.shaft_friction / m.shaft_radius**2,
        rack_damping=c.rack_damping,
        stiffness=eff.stiffness if body else 0.0,
        damping=eff.drive_damping,
        engaged=engaged,
        current_drive=current_drive,
    )


@dataclass
class Mode:
    """One linear system the stepper runs a (sub-)step on: x' = Ad x + Bd w, y = C x + Ds w,
    with SI inputs w (RIG_INPUTS: drive in volts, or in amps for the current-driven system)."""

    current: bool  # the current-driven system (at the limit)
    gap: bool  # in the dead band (the drive's spring not acting)
    Ad: np.ndarray
    Bd: np.ndarray  # (n, 5)
    Ds: np.ndarray  # (len(OUTPUTS), 5)
    g: float  # carriage velocity at the end of the step per newton held on it [m/s / N]


class RigStepper:
    """The finite-element arm of a config with its rig effects, one control step at a time.

    `step(volts, F, M)` holds the volts (clipped at the supply) and the tip loads for one
    control period; `y` holds OUTPUTS after it. `sensors()` is one reading (noise drawn from
    the generator seeded with sensors.seed, scale and offset errors, latency). `reset()`
    returns to rest. The reference of firmware/sil/plant_step.c.
    """

    def __init__(self, cfg, lam: float | None = None, period: float | None = None):
        lam = cfg.loop["lambda"] if lam is None else float(lam)
        self.cfg, self.lam = cfg, lam
        self.period = cfg.loop.sample_period if period is None else float(period)
        eff = effects(cfg)
        self.effects = eff
        self.linear = not eff.nonlinear
        self.substeps = 1 if self.linear else int(cfg.plant.substeps)
        m = cfg.motor
        self.supply = m.supply_voltage
        self.resistance = m.resistance
        self.emf = m.back_emf_constant / cfg.carriage.pinion_radius  # K_b / r_1 [V s/m]
        self.half_backlash = eff.backlash / 2
        model: fe.Plant | None = None
        systems = [(False, False)]
        if eff.limits_current:
            systems.append((True, False))
        if eff.backlash > 0:
            systems += [(cur, True) for cur, _ in list(systems)]
        self.modes: dict[tuple[bool, bool], Mode] = {}
        for cur, gap in systems:
            rig = None
            if eff.nonlinear or eff.compliant:
                rig = rig_drive(cfg, eff, engaged=not gap, current_drive=cur)
            p = fe.Plant.from_config(cfg, input="voltage", fraction=lam, rig=rig)
            if model is None:
                model = p  # the first: the engaged, voltage-driven plant (its frequencies, its rest state)
            Ad, Bd = p.discretize(self.period) if self.linear else p.substep_matrices(self.period)
            scale = p.input_scale()
            if rig is None:  # the rigid linear plant of eq. (6): its three inputs, two more at zero
                Bd = np.c_[Bd, np.zeros((Bd.shape[0], 2))]
                scale = np.r_[scale, 0.0, 0.0]
            names = p.output_names
            rows = [names.index("base" if k == "motor" and "motor" not in names else k) for k in OUTPUTS]
            D = p.D if p.D.shape[1] == 5 else np.c_[p.D, np.zeros((p.D.shape[0], 2))]
            Bsi = Bd * scale
            mode = Mode(cur, gap, Ad, Bsi, D[rows] * scale, 0.0)
            if (cur, gap) == (False, False):  # the first: output and decision rows (the same in every system)
                self._C = p.C[rows]
                self._rows = {k: p.C[names.index(k)] for k in ("base_velocity",)}
                if rig is not None:
                    for k in ("motor_velocity", "drive_deflection", "drive_deflection_rate"):
                        self._rows[k] = p.C[names.index(k)]
                self._ix = p._ix if p.has_current else -1
                self._iscale = p._iscale
            mode.g = float(self._rows["base_velocity"] @ Bsi[:, 3]) if rig is not None else 0.0
            if eff.friction and not mode.g > 0:
                raise ConfigError(
                    "plant.substeps",
                    f"friction needs the carriage's velocity response over one sub-step to be positive "
                    f"(it is {mode.g:g} m/s per N): use more sub-steps",
                )
            self.modes[(cur, gap)] = mode
        assert model is not None
        self.model: fe.Plant = model
        self.n = model._nx
        s = cfg.sensors
        self.count_length = 2 * np.pi * cfg.carriage.pinion_radius / s.encoder_cpr  # m per count
        self.noise = np.array([s.strain_noise, s.force_noise, s.moment_noise])
        self.reset()

    # -- state --------------------------------------------------------------------------------
    def reset(self) -> None:
        """At rest, undeformed, carriage stuck (if there is friction), noise re-seeded, the
        latency buffer empty."""
        self.x = self.model.initial_state()
        mode = self.modes[(False, False)]
        self.y = self._C @ self.x  # no input held yet
        self.w = np.zeros(5)
        self.last_mode = mode
        self.stuck = True
        self.rng = np.random.default_rng(self.cfg.sensors.seed)
        self.readings: deque = deque(maxlen=self.effects.latency + 1)

    # -- stepping ---------------------------------------------------------------------------
    def step(self, volts: float, F: float = 0.0, M: float = 0.0) -> None:
        """One control period with `volts` (clipped at the supply) and the tip loads held."""
        u = min(max(float(volts), -self.supply), self.supply)
        if self.linear:
            mode = self.modes[(False, False)]
            w = np.array([u, F, M, 0.0, 0.0])
            self.x = self._advance(mode, self.x, w)
            self.y = self._C @ self.x + mode.Ds @ w
            self.w, self.last_mode = w, mode
            return
        eff = self.effects
        x = self.x
        for _ in range(self.substeps):
            cur, drive = False, u
            if eff.limits_current:
                cur, drive = self._current(x, u)
            gap, pair = False, 0.0
            if eff.backlash > 0:
                gap, pair = self._contact(x)
            mode = self.modes[(cur, gap)]
            w = np.array([drive, F, M, 0.0, pair])
            xn = self._advance(mode, x, w)
            if eff.friction:
                v_free = float(self._rows["base_velocity"] @ xn)
                f_stop = -v_free / mode.g
                if abs(f_stop) <= (eff.static if self.stuck else eff.coulomb):
                    f, self.stuck = f_stop, True
                else:
                    f, self.stuck = -math.copysign(eff.coulomb, v_free), False
                w[3] = f
                xn = xn + mode.Bd[:, 3] * f
            x = xn
        self.x = x
        self.y = self._C @ x + mode.Ds @ w
        self.w, self.last_mode = w, mode

    def _advance(self, mode: Mode, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """One (sub-)step of a linear system: Ad x + Bd w."""
        return mode.Ad @ x + mode.Bd @ w

    def _current(self, x, u) -> tuple[bool, float]:
        """(current-driven?, the drive input: volts, or the held current in amps)."""
        limit = self.effects.current_limit
        vm = float(self._rows.get("motor_velocity", self._rows["base_velocity"]) @ x)
        if self._ix < 0:  # L = 0: the current follows the voltage at once
            i = (u - self.emf * vm) / self.resistance
            return (True, math.copysign(limit, i)) if abs(i) > limit else (False, u)
        i = float(x[self._ix]) * self._iscale
        if abs(i) > limit:  # a voltage sub-step ran past the limit: the drive holds it there
            i = math.copysign(limit, i)
            x[self._ix] = i / self._iscale
        rising = math.copysign(1.0, i) * (u - self.resistance * i - self.emf * vm) > 0
        return (abs(i) >= limit and rising), u

    def _contact(self, x) -> tuple[bool, float]:
        """(in the dead band?, the spring's offset force pair [N])."""
        eff, half = self.effects, self.half_backlash
        d = float(self._rows["drive_deflection"] @ x)
        if abs(d) <= half:
            return True, 0.0
        side = math.copysign(1.0, d)
        force = eff.stiffness * (d - side * half) + eff.drive_damping * float(self._rows["drive_deflection_rate"] @ x)
        if force * side <= 0:  # the teeth would pull: they part
            return True, 0.0
        return False, -side * eff.stiffness * half

    # -- sensors ------------------------------------------------------------------------------
    def measure(self, noise: bool = True) -> dict:
        """A reading of the present outputs (one noise draw, in the order strain, force, moment)."""
        eff, y = self.effects, self.y
        g = self.rng.standard_normal(3)
        if not noise:
            g = np.zeros(3)
        counts = float(np.rint(y[6] * eff.encoder_gain / self.count_length))
        return {
            "encoder_counts": int(counts) if abs(counts) <= 2147483647.0 else -(2**31),
            "root_strain": float(eff.strain_gain * y[3] + eff.strain_offset + self.noise[0] * g[0]),
            "tip_force": float(y[4] + eff.force_offset + self.noise[1] * g[1]),
            "tip_moment": float(y[5] + eff.moment_offset + self.noise[2] * g[2]),
        }

    def sensors(self, noise: bool = True) -> dict:
        """The reading the firmware gets now: measured now, delivered `latency` readings later
        (the first reading stands in for the ones before it)."""
        self.readings.append(self.measure(noise))
        return self.readings[0]

    # -- the C stepper's plan -----------------------------------------------------------------
    def plan(self, loads_F, loads_M, k: int, noise: np.ndarray) -> bytes:
        """The plant part of a plan of firmware/sil/plant_step.c: this stepper as it stands
        (state, outputs, stick state, latency buffer), the tip loads per step (index k on), and
        the pre-drawn noise (readings x 3) that its next readings use in order. Layout: magic,
        version, PLAN_INTS (i32), PLAN_DOUBLES (f64), then the f64 arrays x (n), y (nout), w (5),
        C (nout x n), the rows of the carriage velocity, motor velocity, drive deflection and its
        rate (n each), per system in SYSTEMS order that exists Ad (n x n), Bd (n x 5), Ds
        (nout x 5), g, then loads F, M, noise, and the buffered readings (i32 counts, 3 f64)."""
        eff = self.effects
        present = [key for key in SYSTEMS if key in self.modes]
        ring = list(self.readings)
        ints = dict(
            n=self.n,
            nout=len(OUTPUTS),
            nsys=len(present),
            substeps=self.substeps,
            linear=int(self.linear),
            friction=int(eff.friction),
            current_limit=int(eff.limits_current),
            backlash=int(eff.backlash > 0),
            current_index=self._ix,
            latency=eff.latency,
            buffered=len(ring),
            stuck=int(self.stuck),
            last_sys=present.index((self.last_mode.current, self.last_mode.gap)),
            k=int(k),
            nloads=len(loads_F),
            nnoise=len(noise),
        )
        dbl = dict(
            supply=self.supply,
            resistance=self.resistance,
            emf=self.emf,
            current_limit=eff.current_limit if eff.limits_current else 0.0,
            current_scale=self._iscale,
            coulomb=eff.coulomb,
            static=eff.static,
            stiffness=eff.stiffness if eff.compliant else 0.0,
            drive_damping=eff.drive_damping,
            half_backlash=self.half_backlash,
            count_length=self.count_length,
            strain_noise=self.noise[0],
            force_noise=self.noise[1],
            moment_noise=self.noise[2],
            encoder_gain=eff.encoder_gain,
            strain_gain=eff.strain_gain,
            strain_offset=eff.strain_offset,
            force_offset=eff.force_offset,
            moment_offset=eff.moment_offset,
        )
        assert tuple(ints) == PLAN_INTS and tuple(dbl) == PLAN_DOUBLES

        def f64(a):
            return np.ascontiguousarray(a, dtype="<f8").tobytes()

        zero = np.zeros(self.n)
        rows = self._rows
        parts = [
            PLAN_MAGIC,
            struct.pack("<I", PLAN_VERSION),
            struct.pack(f"<{len(ints)}i", *ints.values()),
            struct.pack(f"<{len(dbl)}d", *dbl.values()),
            f64(self.x),
            f64(self.y),
            f64(self.w),
            f64(self._C),
            f64(rows["base_velocity"]),
            f64(rows.get("motor_velocity", rows["base_velocity"])),
            f64(rows.get("drive_deflection", zero)),
            f64(rows.get("drive_deflection_rate", zero)),
        ]
        for key in present:
            md = self.modes[key]
            parts += [f64(md.Ad), f64(md.Bd), f64(md.Ds), f64([md.g])]
        parts += [f64(loads_F), f64(loads_M), f64(noise)]
        for r in ring:
            parts.append(struct.pack("<i3d", r["encoder_counts"], r["root_strain"], r["tip_force"], r["tip_moment"]))
        return b"".join(parts)
