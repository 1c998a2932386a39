"""TOML configuration: one declarative schema per kind of system, strict validation.

Every config file names its `kind` at the top. The schema of that kind lists every section and
field with its type, SI unit, constraint and meaning; docs/config.md is generated from the
same schema (`flexarm config-doc`, `make docs`), so documentation and validation cannot drift.

A bad config raises `ConfigError` naming one field and one problem; the CLI turns it into a
single line on stderr and exit code 2 before any output is written.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

__all__ = [
    "ConfigError",
    "positive",
    "nonnegative",
    "fraction",
    "between",
    "one_of",
    "Field",
    "Section",
    "Schema",
    "F",
    "RACK_ARM",
    "SPRING_LINK",
    "DH_ARM",
    "SCHEMAS",
    "ConfigNode",
    "Config",
    "check_table",
    "validate",
    "CROSS_CHECKS",
    "load",
    "TRUTH_KINDS",
    "TRUTH_SECTIONS",
    "check_truth",
    "truth_config",
    "load_truth",
    "ROBUST_SETTINGS",
    "ROBUST_DIST",
    "check_robust",
    "robust_vary",
    "markdown_reference",
]


class ConfigError(ValueError):
    """A config that cannot be used. `where` is the dotted field name (or the file)."""

    def __init__(self, where: str, problem: str):
        super().__init__(f"{where}: {problem}")
        self.where = where
        self.problem = problem


# ---------------------------------------------------------------------------------------------
# Constraints: each returns None when the value is fine, else a short phrase.


def positive(v):
    return None if v > 0 else "must be > 0"


def nonnegative(v):
    return None if v >= 0 else "must be >= 0"


def fraction(v):
    return None if 0.0 <= v <= 1.0 else "must be in [0, 1]"


def between(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be in [{lo}, {hi}]"

    check.__doc__ = f"in [{lo}, {hi}]"
    return check


def one_of(*choices):
    def check(v):
        return None if v in choices else "must be one of " + ", ".join(map(repr, choices))

    check.__doc__ = "one of " + ", ".join(choices)
    return check


positive.__doc__ = "> 0"
nonnegative.__doc__ = ">= 0"
fraction.__doc__ = "in [0, 1]"


@dataclass(frozen=True)
class Field:
    name: str
    type: str  # "float", "int", "bool", "str", "floats" (list of floats)
    unit: str  # SI unit, "-" for dimensionless, "" for non-numeric
    doc: str
    check: Callable[[Any], str | None] | None = None
    default: Any = None  # None: the field is required


@dataclass(frozen=True)
class Section:
    name: str
    doc: str
    fields: tuple[Field, ...]
    repeated: bool = False  # [[name]] array of tables (e.g. one per joint)
    optional: bool = False  # the whole section may be left out
    fields_by_name: Mapping[str, Field] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "fields_by_name", {f.name: f for f in self.fields})


@dataclass(frozen=True)
class Schema:
    kind: str
    doc: str
    sections: tuple[Section, ...]


# ---------------------------------------------------------------------------------------------
# Schemas. Add a kind by adding a Schema to SCHEMAS; keep every field documented with its unit.

F = Field
RACK_ARM = Schema(
    "rack_arm",
    "A uniform flexible beam clamped on a carriage that a DC motor drives along a rack "
    "(Sasaki & Inooka), with a tip payload and a tip force and moment from the environment.",
    (
        Section(
            "beam",
            "Uniform Euler-Bernoulli beam, clamped at the carriage.",
            (
                F("length", "float", "m", "length l of the beam", positive),
                F("youngs_modulus", "float", "Pa", "Young's modulus E", positive),
                F("density", "float", "kg/m^3", "mass density rho", positive),
                F("width", "float", "m", "cross-section width (bending is across the thickness)", positive),
                F("thickness", "float", "m", "cross-section thickness", positive),
                F(
                    "kelvin_voigt",
                    "float",
                    "s",
                    "internal (Kelvin-Voigt) damping c: stress = E(1 + c d/dt) strain",
                    nonnegative,
                ),
            ),
        ),
        Section(
            "payload",
            "Rigid payload at the tip.",
            (
                F("mass", "float", "kg", "payload mass M_p", nonnegative),
                F("inertia", "float", "kg m^2", "payload rotary inertia J_p about the tip", nonnegative),
            ),
        ),
        Section(
            "carriage",
            "Carriage (arm base) on the rack.",
            (
                F("mass", "float", "kg", "carriage mass M_0", positive),
                F("rack_damping", "float", "N s/m", "viscous damping c_s between carriage and rack", nonnegative),
                F("pinion_radius", "float", "m", "pinion radius r_1 (rack travel per motor radian)", positive),
            ),
        ),
        Section(
            "drive",
            "The drive train between the motor (with its encoder) and the carriage: pinion teeth, rack and "
            "shaft torsion reflected through r_1; leave the section out for a stiff drive. The static "
            "correction table (flexarm correct) uses the compliance; the finite-element plant makes the "
            "motor a body of its own on this spring and dead band (docs/rig.md).",
            (
                F(
                    "compliance",
                    "float",
                    "m/N",
                    "carriage travel per newton of load at a fixed motor angle (0: a stiff drive)",
                    nonnegative,
                ),
                F(
                    "damping",
                    "float",
                    "N s/m",
                    "viscous damping in the drive's spring (acts while the teeth are in contact)",
                    between(0.0, 1e6),
                    default=0.0,
                ),
                F(
                    "backlash",
                    "float",
                    "m",
                    "total dead band of pinion and rack, as carriage travel (0: none); needs compliance > 0",
                    between(0.0, 0.01),
                    default=0.0,
                ),
            ),
            optional=True,
        ),
        Section(
            "motor",
            "DC motor driving the pinion, armature-voltage input.",
            (
                F("resistance", "float", "ohm", "armature resistance R", positive),
                F(
                    "inductance",
                    "float",
                    "H",
                    "armature inductance L (used by the SIL plant; 0 neglects it)",
                    nonnegative,
                ),
                F("torque_constant", "float", "N m/A", "torque constant K_tau", positive),
                F("back_emf_constant", "float", "V s/rad", "back-EMF constant K_b", positive),
                F("rotor_inertia", "float", "kg m^2", "rotor inertia J_m1 (reflected through r_1)", nonnegative),
                F("shaft_inertia", "float", "kg m^2", "shaft inertia J_m2 (reflected through r_2)", nonnegative),
                F("shaft_radius", "float", "m", "radius r_2 that reflects the shaft inertia and friction", positive),
                F("rotor_friction", "float", "N m s", "viscous friction eps_1 of the rotor", nonnegative),
                F("shaft_friction", "float", "N m s", "viscous friction eps_2 of the shaft", nonnegative),
                F("supply_voltage", "float", "V", "drive supply: commands saturate at +/- this", positive),
                F(
                    "current_limit",
                    "float",
                    "A",
                    "armature current limit of the drive: the largest |i| it delivers (flexarm invert --fastest "
                    "keeps the exact inverse's |i| = |u - K_b omega|/R, with L > 0 through R + L d/dt, within it)",
                    positive,
                    default=5.0,
                ),
            ),
        ),
        Section(
            "task",
            "Desired tip motion (Sasaki's bang-bang move) and the tip load from the environment.",
            (
                F("stroke", "float", "m", "tip travel of the bang-bang move (0: hold the tip still)"),
                F("move_start", "float", "s", "time the tip move starts", nonnegative),
                F("move_duration", "float", "s", "duration of the move (half accelerating, half braking)", positive),
                F("end_time", "float", "s", "end of the computed horizon", positive),
                F("force_amplitude", "float", "N", "final tip force F along the travel (ramped in)"),
                F("force_onset", "float", "s", "time the tip force starts to rise", nonnegative),
                F("force_rise", "float", "s", "rise time of the tip force ramp", positive),
                F("moment_amplitude", "float", "N m", "final tip moment M (ramped in)"),
                F("moment_onset", "float", "s", "time the tip moment starts to rise", nonnegative),
                F("moment_rise", "float", "s", "rise time of the tip moment ramp", positive),
            ),
        ),
        Section(
            "inverse",
            "Numerical inverse Laplace transform of the inverse dynamics.",
            (
                F("sample_period", "float", "s", "output grid step of the computed tables", positive),
                F(
                    "input",
                    "str",
                    "",
                    "input the inverse solves for: voltage (DC motor) or base_motion (prescribed base)",
                    one_of("voltage", "base_motion"),
                ),
                F(
                    "contour",
                    "str",
                    "",
                    "Bromwich contour: auto (= fft); fft (fixed line Re s = sigma between 0 and the "
                    "first RHP pole, its trapezoid sum over the time grid as one FFT: a few thousand evaluations of "
                    "the exact model, aliasing, truncation and round-off estimated and checked); hosono (Hosono's "
                    "series on Re s = a/t, causal: at early times it crosses the RHP poles); line (the fixed line "
                    "refined node by node by flexarm.laplace.invert_line)",
                    one_of("auto", "fft", "hosono", "line"),
                ),
                F("hosono_a", "float", "-", "Hosono's parameter a (error ~ e^{-2a})", positive),
                F(
                    "terms",
                    "int",
                    "-",
                    "least Hosono series terms per time (lengthened with t to cover "
                    "the band; the fft and line contours choose their own nodes)",
                    positive,
                ),
                F(
                    "bandwidth",
                    "float",
                    "Hz",
                    "band limit f_c of the inverse: the task transforms are multiplied by "
                    "exp((s/2 pi f_c)^2), a Gaussian smoothing of std sqrt(2)/(2 pi f_c) in time (the damped beam's exact "
                    "inverse of a move with jumps in acceleration does not exist without one)",
                    positive,
                    default=50.0,
                ),
            ),
        ),
        Section(
            "loop",
            "Fixed-step closed loop of the firmware (lambda-output inversion).",
            (
                F("sample_period", "float", "s", "control step", positive),
                F("lambda", "float", "-", "output point as a fraction of the beam length (0 base, 1 tip)", fraction),
                F("modes", "int", "-", "assumed modes in the firmware's model", between(1, 4)),
                F(
                    "allow_unstable",
                    "bool",
                    "",
                    "allow lambda >= lambda0 (unstable zero dynamics; for tests of the fault path)",
                ),
                F(
                    "pd_natural_frequency",
                    "float",
                    "rad/s",
                    "natural frequency of the closed-loop poles of the PD on y (Kp = w^2)",
                    positive,
                    default=40.0,
                ),
                F(
                    "pd_damping_ratio",
                    "float",
                    "-",
                    "damping ratio of those poles (Kd = 2 zeta w)",
                    positive,
                    default=0.8,
                ),
                F(
                    "kalman_force_noise",
                    "float",
                    "N",
                    "Kalman process noise: std of the unmodelled force on the carriage per step",
                    positive,
                    default=0.05,
                ),
                F(
                    "kalman_modal_noise",
                    "float",
                    "N",
                    "Kalman process noise: std of the unmodelled generalised force on each mode per step",
                    positive,
                    default=0.01,
                ),
                F(
                    "strain_per_count",
                    "float",
                    "-",
                    "strain gauge resolution: strain per raw count",
                    positive,
                    default=1e-7,
                ),
                F("slew_rate", "float", "V/s", "slew limit of the armature voltage command", positive, default=2e4),
                F(
                    "y_err_max",
                    "float",
                    "m",
                    "divergence fault when abs(y_d - y^) exceeds this",
                    positive,
                    default=0.02,
                ),
                F(
                    "position_max",
                    "float",
                    "m",
                    "divergence fault when an estimated position-like state (x_b or a modal coordinate) exceeds this",
                    positive,
                    default=1.0,
                ),
                F(
                    "velocity_max",
                    "float",
                    "m/s",
                    "divergence fault when an estimated velocity-like state exceeds this",
                    positive,
                    default=5.0,
                ),
                F(
                    "plant_modes",
                    "int",
                    "-",
                    "modes of the many-mode plant of the host's closed-loop pre-check",
                    between(2, 40),
                    default=12,
                ),
            ),
        ),
        Section(
            "plant",
            "Finite-element plant (flexarm.plant): verification runs and the SIL plant node.",
            (
                F(
                    "elements",
                    "int",
                    "-",
                    "Hermite cubic beam elements (above 100 the stiff top modes cost double-precision accuracy)",
                    between(20, 100),
                ),
                F(
                    "substeps",
                    "int",
                    "-",
                    "exact (matrix-exponential) sub-steps per control step; friction, current limit and "
                    "backlash are decided at the start of each (docs/rig.md)",
                    between(1, 1000),
                ),
            ),
        ),
        Section(
            "sensors",
            "Sensor models of the SIL plant node; every noise is Gaussian, zero mean.",
            (
                F(
                    "encoder_cpr",
                    "int",
                    "-",
                    "pinion encoder counts per revolution after quadrature (e.g. 4096 lines x 4)",
                    positive,
                ),
                F("strain_noise", "float", "-", "standard deviation of the root strain gauge reading", nonnegative),
                F("force_noise", "float", "N", "standard deviation of the wrist force reading", nonnegative),
                F("moment_noise", "float", "N m", "standard deviation of the wrist moment reading", nonnegative),
                F("seed", "int", "-", "seed of the noise generator: equal seeds give equal runs", nonnegative),
            ),
        ),
        Section(
            "rig",
            "Effects of the real rig that the tables and the firmware's model leave out; the finite-element "
            "plant (SIL, flexarm simulate --plant fe) runs them. Each is off at its default; leave the "
            "section out for none (docs/rig.md).",
            (
                F(
                    "coulomb_friction",
                    "float",
                    "N",
                    "Coulomb (kinetic) friction F_c between carriage and rack, beside carriage.rack_damping; "
                    "the u_ff table carries it (docs/identify.md#friction-in-the-tables)",
                    between(0.0, 1e6),
                    default=0.0,
                ),
                F(
                    "static_friction_ratio",
                    "float",
                    "-",
                    "static (breakaway) friction as a multiple of coulomb_friction: F_s = ratio F_c",
                    between(1.0, 10.0),
                    default=1.0,
                ),
                F(
                    "current_limited",
                    "bool",
                    "",
                    "the drive holds the armature current within motor.current_limit (the torque saturates); "
                    "false: it delivers any current",
                    default=False,
                ),
                F(
                    "encoder_scale_error",
                    "float",
                    "-",
                    "relative scale error of the encoder: it counts (1 + this) times the motor's travel",
                    between(-0.5, 0.5),
                    default=0.0,
                ),
                F(
                    "strain_gain_error",
                    "float",
                    "-",
                    "relative gain error of the strain gauge: it reads (1 + this) times the strain, plus its offset",
                    between(-0.5, 0.5),
                    default=0.0,
                ),
                F(
                    "strain_offset",
                    "float",
                    "-",
                    "offset of the strain gauge reading (an unbalanced bridge)",
                    between(-1e-3, 1e-3),
                    default=0.0,
                ),
                F(
                    "force_offset",
                    "float",
                    "N",
                    "offset of the wrist sensor's force reading",
                    between(-1e3, 1e3),
                    default=0.0,
                ),
                F(
                    "moment_offset",
                    "float",
                    "N m",
                    "offset of the wrist sensor's moment reading",
                    between(-1e3, 1e3),
                    default=0.0,
                ),
                F(
                    "latency_steps",
                    "int",
                    "-",
                    "the firmware gets the SENSORS reading of this many control steps ago",
                    between(0, 64),
                    default=0,
                ),
                F(
                    "jitter",
                    "float",
                    "s",
                    "real-time runs: each SENSORS frame leaves up to this late (uniform, seeded from sensors.seed); "
                    "less than loop.sample_period",
                    between(0.0, 1.0),
                    default=0.0,
                ),
            ),
            optional=True,
        ),
        Section(
            "sil",
            "Software-in-the-loop runs (flexarm sil): timing, fault injection and the bounds the checks use.",
            (
                F(
                    "mode",
                    "str",
                    "",
                    "law of the main run: ff (feed-forward), loop (lambda-loop) or both",
                    one_of("ff", "loop", "both"),
                    default="both",
                ),
                F(
                    "timing",
                    "str",
                    "",
                    "lockstep (plant sends SYNC, waits for the command) or realtime (wall clock)",
                    one_of("lockstep", "realtime"),
                    default="lockstep",
                ),
                F(
                    "command_timeout",
                    "float",
                    "s",
                    "lockstep: wall time the plant waits for a command before counting it missing",
                    positive,
                    default=0.5,
                ),
                F(
                    "tip_rms_bound",
                    "float",
                    "-",
                    "bound on the RMS tip error, as a fraction of the stroke",
                    positive,
                    default=0.02,
                ),
                F(
                    "unstable_lambda",
                    "float",
                    "-",
                    "lambda of the unstable scenario (above lambda0, run with allow_unstable)",
                    fraction,
                    default=0.55,
                ),
                F(
                    "divergence_steps_max",
                    "int",
                    "-",
                    "unstable scenario: the divergence fault must come within this many running steps",
                    positive,
                    default=2000,
                ),
                F(
                    "fault_zero_steps",
                    "int",
                    "-",
                    "after a fault the command must be 0 V within this many steps",
                    positive,
                    default=3,
                ),
                F(
                    "drop_fraction",
                    "float",
                    "-",
                    "fraction of SENSORS frames dropped in the drop scenario",
                    fraction,
                    default=0.01,
                ),
                F(
                    "drop_error_factor",
                    "float",
                    "-",
                    "drop scenario: RMS tip error at most this times the nominal one (else a clean sensor-timeout fault)",
                    positive,
                    default=2.0,
                ),
                F(
                    "stop_time",
                    "float",
                    "s",
                    "plant-stop scenario: task time at which the plant node goes silent",
                    positive,
                    default=1.0,
                ),
                F(
                    "stop_fault_time",
                    "float",
                    "s",
                    "plant-stop scenario: the sensor-timeout fault must come within this wall time",
                    positive,
                    default=0.5,
                ),
                F(
                    "garbage_per_step",
                    "float",
                    "-",
                    "garbage scenario: mean number of invalid frames injected per step",
                    positive,
                    default=0.5,
                ),
                F(
                    "realtime_miss_fraction",
                    "float",
                    "-",
                    "realtime scenario on a native bus: bound on deadline misses per step (a VM run reports them)",
                    fraction,
                    default=0.0,
                ),
                F(
                    "vm_cpus",
                    "int",
                    "-",
                    "CPUs of the throwaway VM (TCG) when the host kernel has no CAN",
                    between(1, 4),
                    default=1,
                ),
                F("vm_memory", "int", "MiB", "memory of the throwaway VM", between(256, 2048), default=1024),
                F(
                    "vm_clock",
                    "str",
                    "",
                    "VM clock: icount (1 ns per guest instruction, independent of the host's load) or host (wall clock)",
                    one_of("icount", "host"),
                    default="icount",
                ),
            ),
            optional=True,
        ),
        Section(
            "ident",
            "Identification run of the firmware (IDENT mode, flexarm identify): a multisine on the armature voltage "
            "(one period is the IDENT table), then a slow voltage ramp for the friction, while a weak hold on the "
            "encoder keeps the carriage near its start.",
            (
                F("f_min", "float", "Hz", "lowest excited frequency", between(0.01, 100.0), default=0.5),
                F("f_max", "float", "Hz", "highest excited frequency", between(0.1, 1000.0), default=60.0),
                F(
                    "lines",
                    "int",
                    "-",
                    "excited lines, log-spaced from f_min to f_max (harmonics of 1/period; repeats merge)",
                    between(2, 2000),
                    default=100,
                ),
                F(
                    "period",
                    "float",
                    "s",
                    "period of the multisine: its frequency resolution is 1/period",
                    between(0.5, 20.0),
                    default=10.0,
                ),
                F("amplitude", "float", "V", "peak armature voltage of the multisine", positive, default=1.5),
                F(
                    "periods",
                    "int",
                    "-",
                    "multisine periods played (the first settle_periods are the transient)",
                    between(2, 100),
                    default=5,
                ),
                F(
                    "settle_periods",
                    "int",
                    "-",
                    "leading periods flexarm identify leaves out (the response settles into its period)",
                    between(0, 10),
                    default=1,
                ),
                F(
                    "hold_bandwidth",
                    "float",
                    "Hz",
                    "bandwidth of the hold on the encoder (its closed-loop pole on the design's rigid carriage)",
                    between(1e-3, 10.0),
                    default=0.1,
                ),
                F(
                    "travel_max",
                    "float",
                    "m",
                    "divergence fault when the carriage moves farther than this from its start",
                    positive,
                    default=0.15,
                ),
                F(
                    "ramp_peak",
                    "float",
                    "V",
                    "peak of the friction ramp after the multisine (0 V, up, down through 0, back; 0: no ramp)",
                    nonnegative,
                    default=0.3,
                ),
                F("ramp_rate", "float", "V/s", "slope of the friction ramp", positive, default=0.1),
                F(
                    "ramp_pause",
                    "float",
                    "s",
                    "0 V (the hold alone) between the multisine and the ramp, while the beam's vibration decays",
                    between(0.0, 60.0),
                    default=8.0,
                ),
            ),
            optional=True,
        ),
    ),
)

SPRING_LINK = Schema(
    "spring_link",
    "De Luca, Lucibello & Ulivi's case study: one planar link in two rigid parts joined by a torsional "
    "spring, driven at the hub by a direct-drive motor (torque input), lambda-output inversion.",
    (
        Section(
            "link",
            "The two rigid parts: part 1 at the hub, part 2 beyond the spring.",
            (
                F("l1", "float", "m", "length of part 1 (hub to spring)", positive),
                F("l2", "float", "m", "length of part 2 (spring to tip)", positive),
                F("lc1", "float", "m", "centre of mass of part 1, from the hub", nonnegative),
                F("lc2", "float", "m", "centre of mass of part 2, from the spring", nonnegative),
                F("m1", "float", "kg", "mass of part 1", positive),
                F("m2", "float", "kg", "mass of part 2 (payload included)", positive),
                F("I1", "float", "kg m^2", "inertia of part 1 about its centre of mass", nonnegative),
                F("I2", "float", "kg m^2", "inertia of part 2 about its centre of mass", nonnegative),
            ),
        ),
        Section(
            "joint",
            "Hub friction and the spring.",
            (
                F("motor_friction", "float", "N m s/rad", "viscous friction f1 at the motor axis", nonnegative),
                F("spring_stiffness", "float", "N m/rad", "torsional spring constant K", positive),
                F("spring_damping", "float", "N m s/rad", "viscous damping f2 in the spring", nonnegative),
            ),
        ),
        Section(
            "task",
            "Bang-bang acceleration move of the output angle y.",
            (
                F("accel", "float", "rad/s^2", "acceleration of the first half (the second half brakes with -accel)"),
                F("start", "float", "s", "time the move starts", nonnegative),
                F("duration", "float", "s", "duration of the move", positive),
                F("end_time", "float", "s", "end of the simulated horizon", positive),
            ),
        ),
        Section(
            "loop",
            "Output choice, integration and the closed loop.",
            (
                F("lambda", "float", "-", "output point as a fraction of part 2 (0 the spring, 1 the tip)", fraction),
                F("sample_period", "float", "s", "integration step (the seed's RK2 at 1 ms)", positive),
                F("pd_natural_frequency", "float", "rad/s", "natural frequency of the PD poles on y", positive),
                F("pd_damping_ratio", "float", "-", "damping ratio of the PD poles", positive),
                F(
                    "allow_unstable",
                    "bool",
                    "",
                    "allow lambda >= lambda0 (the run then diverges; for the seed's instability figure)",
                ),
                F(
                    "divergence_bound",
                    "float",
                    "-",
                    "stop the run when abs(u) (N m) or the max-norm of the state exceeds this",
                    positive,
                    default=1e3,
                ),
            ),
        ),
    ),
)

DH_ARM = Schema(
    "dh_arm",
    "A serial arm with compliant joints and flexible links in quasi-static contact (Bicchi & "
    "Melchiorri): standard Denavit-Hartenberg chain, frame i at the distal end of link i, the "
    "end-effector frame E = frame n; `flexarm correct` finds joint set-points that cancel the "
    "base wrench error.",
    (
        Section(
            "joint",
            "Joint i and the link i after it, base to tip, one [[joint]] table each. "
            "The flexible part of link i is the beam of length a along x_i; the offset d is rigid.",
            (
                F("type", "str", "", "joint type", one_of("revolute", "prismatic")),
                F("a", "float", "m", "DH link length a_i (the flexible beam)", nonnegative),
                F("alpha", "float", "rad", "DH twist alpha_i about x_i"),
                F("d", "float", "m", "DH offset d_i along z_{i-1} (fixed part for a prismatic joint)"),
                F("theta", "float", "rad", "DH angle offset theta_i about z_{i-1} (fixed part for a revolute joint)"),
                F(
                    "setpoint",
                    "float",
                    "rad or m",
                    "encoder set-point q_i before correction (added to theta_i or d_i)",
                    default=0.0,
                ),
                F(
                    "compliance",
                    "float",
                    "rad/(N m) or m/N",
                    "joint compliance k_c: deflection per joint torque (force); 0 is rigid",
                    nonnegative,
                ),
                F("axial_stiffness", "float", "N", "link EA", positive),
                F(
                    "bending_stiffness_y",
                    "float",
                    "N m^2",
                    "link EJ_y, bending about y_i (deflection along z_i)",
                    positive,
                ),
                F(
                    "bending_stiffness_z",
                    "float",
                    "N m^2",
                    "link EJ_z, bending about z_i (deflection along y_i)",
                    positive,
                ),
                F("torsional_stiffness", "float", "N m^2", "link GJ_o, twist about x_i", positive),
            ),
            repeated=True,
        ),
        Section(
            "load",
            "Wrench the environment applies at the end effector.",
            (
                F(
                    "wrench",
                    "floats",
                    "N, N m",
                    "^E w = (f_x, f_y, f_z, m_x, m_y, m_z) measured in frame E, about its origin",
                ),
            ),
        ),
        Section(
            "task",
            "Wanted base wrench.",
            (F("wrench", "floats", "N, N m", "^B w_d = (f, m) in the base frame, about the base origin"),),
        ),
        Section(
            "solver",
            "Set-point correction: V = e^T P e / 2 with P = diag(1/F^2 (3x), 1/M^2 (3x)).",
            (
                F(
                    "method",
                    "str",
                    "",
                    "default (Gauss-Newton) or seed (steepest descent with adaptive gain)",
                    one_of("default", "seed"),
                    default="default",
                ),
                F("force_scale", "float", "N", "force F that counts as one unit of error in P", positive, default=1.0),
                F(
                    "moment_scale",
                    "float",
                    "N m",
                    "moment M that counts as one unit of error in P",
                    positive,
                    default=1.0,
                ),
                F(
                    "length_scale",
                    "float",
                    "m",
                    "prismatic travel that counts like one radian in joint-space steps",
                    positive,
                    default=1.0,
                ),
                F("tolerance", "float", "-", "default method: stop when V < this", positive, default=1e-12),
                F("max_iterations", "int", "-", "default method: iteration limit", positive, default=20),
                F(
                    "secondary",
                    "str",
                    "",
                    "default method: which solution of a redundant task: none (end of "
                    "minimum-norm steps) or nearest (nearest to the encoder set-points; SQP after the "
                    "minimum-norm steps, 10-20 iterations in all on the seed examples)",
                    one_of("none", "nearest"),
                    default="none",
                ),
                F(
                    "seed_tolerance",
                    "float",
                    "-",
                    "seed method: stop when V < this (the seed's 1e-6)",
                    positive,
                    default=1e-6,
                ),
                F("seed_max_iterations", "int", "-", "seed method: iteration limit", positive, default=100000),
                F(
                    "seed_max_step",
                    "float",
                    "rad",
                    "seed method: S_n limits every joint step to this",
                    positive,
                    default=0.017453292519943295,
                ),
            ),
        ),
        Section(
            "schedule",
            "Correction table along a sampled schedule (flexarm.statics.dh_joint_corrections).",
            (
                F(
                    "sample_period",
                    "float",
                    "s",
                    "time step of the table; waypoints are interpolated linearly; the serial-arm "
                    "firmware streams one row per step at this period",
                    positive,
                ),
                F(
                    "tracking_error_max_rad",
                    "float",
                    "rad",
                    "serial-arm firmware: a revolute joint's encoder farther than this from its "
                    "set-point faults the run (divergence); no table row may step by more",
                    positive,
                    default=0.01,
                ),
                F(
                    "tracking_error_max_m",
                    "float",
                    "m",
                    "the same for a prismatic joint",
                    positive,
                    default=0.001,
                ),
            ),
            optional=True,
        ),
        Section(
            "waypoint",
            "Schedule points, in time order: nominal set-points and wrenches.",
            (
                F("time", "float", "s", "time of the waypoint", nonnegative),
                F("setpoint", "floats", "rad or m", "nominal encoder set-points, one per joint"),
                F("wrench", "floats", "N, N m", "^E w at this time"),
                F("wrench_desired", "floats", "N, N m", "^B w_d at this time"),
            ),
            repeated=True,
            optional=True,
        ),
        Section(
            "sil",
            "Software in the loop of the serial arm (`flexarm sil` on a dh_arm config with a schedule).",
            (
                F(
                    "servo_time_constant",
                    "float",
                    "s",
                    "each joint servo of the SIL plant follows its set-point as a first-order lag "
                    "with this time constant",
                    positive,
                    default=0.005,
                ),
            ),
            optional=True,
        ),
    ),
)

SCHEMAS: dict[str, Schema] = {s.kind: s for s in (RACK_ARM, SPRING_LINK, DH_ARM)}


# ---------------------------------------------------------------------------------------------
# Loading.


def _freeze(value):
    if isinstance(value, dict):
        return ConfigNode(value)
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


class ConfigNode:
    """Read-only attribute view of a validated section: `cfg.beam.length`."""

    def __init__(self, data: Mapping[str, Any]):
        object.__setattr__(self, "_data", MappingProxyType({k: _freeze(v) for k, v in data.items()}))

    def __getattr__(self, name):
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name):
        return self._data[name]

    def __setattr__(self, name, value):
        raise AttributeError("config is read-only")

    def __contains__(self, name):
        return name in self._data

    def keys(self):
        return self._data.keys()

    def to_dict(self):
        def thaw(v):
            if isinstance(v, ConfigNode):
                return v.to_dict()
            if isinstance(v, tuple):
                return [thaw(x) for x in v]
            return v

        return {k: thaw(v) for k, v in self._data.items()}

    def __repr__(self):
        return f"ConfigNode({self.to_dict()!r})"


class Config(ConfigNode):
    """A validated config. `kind`, `path` and `hash` (SHA-256 of the canonical content, the
    [truth] and [robust] tables left out: the tables a design gives do not depend on the arm it
    is run against, nor on the uncertainty a campaign samples). `overrides`: the truth fields that made this config from a design (`truth_config`),
    empty for a design."""

    def __init__(self, data: Mapping[str, Any], path: Path | None, overrides: Mapping[str, Any] | None = None):
        super().__init__(data)
        design = {k: v for k, v in self.to_dict().items() if k not in ("truth", "robust")}
        canonical = json.dumps(design, sort_keys=True, separators=(",", ":"))
        object.__setattr__(self, "hash", hashlib.sha256(canonical.encode()).hexdigest())
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "overrides", MappingProxyType(dict(overrides or {})))

    @property
    def truth_table(self) -> dict:
        """The config's own [truth] overrides, dotted name -> value ({} when it has none)."""
        return self["truth"].to_dict() if "truth" in self else {}


def _check_value(where: str, f: Field, value: Any):
    if f.type == "bool":
        if not isinstance(value, bool):
            raise ConfigError(where, f"expected true or false, got {value!r}")
        return value
    if f.type == "str":
        if not isinstance(value, str):
            raise ConfigError(where, f"expected a string, got {value!r}")
    elif f.type == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(where, f"expected an integer, got {value!r}")
    elif f.type == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(where, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(where, f"must be finite, got {value!r}")
    elif f.type == "floats":
        if not isinstance(value, list) or not value:
            raise ConfigError(where, f"expected a non-empty list of numbers, got {value!r}")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{where}[{i}]", f"expected a finite number, got {v!r}")
            out.append(float(v))
        value = out
    else:  # pragma: no cover - schema bug
        raise AssertionError(f"unknown field type {f.type}")
    if f.check is not None:
        if f.type == "floats":
            for i, v in enumerate(value):
                problem = f.check(v)
                if problem:
                    raise ConfigError(f"{where}[{i}]", f"{problem} (got {v!r})")
        else:
            problem = f.check(value)
            if problem:
                raise ConfigError(where, f"{problem} (got {value!r})")
    return value


def check_table(where: str, section: Section, table: Any) -> dict:
    """One TOML table checked against `section` (ConfigError naming `where`), defaults filled in."""
    if not isinstance(table, dict):
        raise ConfigError(where, "expected a table")
    for key in table:
        if key not in section.fields_by_name:
            raise ConfigError(f"{where}.{key}", "unknown field")
    out = {}
    for f in section.fields:
        name = f"{where}.{f.name}"
        if f.name not in table:
            if f.default is None:
                raise ConfigError(name, "missing field")
            out[f.name] = f.default
            continue
        out[f.name] = _check_value(name, f, table[f.name])
    return out


def validate(data: Mapping[str, Any], path: Path | None = None) -> Config:
    """Validate parsed TOML `data` against the schema of its `kind`; return a `Config`."""
    kind = data.get("kind")
    if kind is None:
        raise ConfigError("kind", "missing field (one of " + ", ".join(sorted(SCHEMAS)) + ")")
    if kind not in SCHEMAS:
        raise ConfigError("kind", f"unknown kind {kind!r} (one of " + ", ".join(sorted(SCHEMAS)) + ")")
    schema = SCHEMAS[kind]
    known = {s.name: s for s in schema.sections}
    for key in data:
        if key in ("truth", "robust") and kind in TRUTH_KINDS:
            continue
        if key != "kind" and key not in known:
            raise ConfigError(key, "unknown section")
    out: dict[str, Any] = {"kind": kind}
    for s in schema.sections:
        if s.name not in data:
            if s.optional:
                continue
            raise ConfigError(s.name, "missing section")
        if s.repeated:
            items = data[s.name]
            if not isinstance(items, list) or not items:
                raise ConfigError(s.name, f"expected one or more [[{s.name}]] tables")
            out[s.name] = [check_table(f"{s.name}[{i}]", s, t) for i, t in enumerate(items)]
        else:
            out[s.name] = check_table(s.name, s, data[s.name])
    check = CROSS_CHECKS.get(kind)
    if check is not None:
        check(out)
    if "truth" in data and kind in TRUTH_KINDS:
        overrides = check_truth(data["truth"], schema)
        _truth_arm(out, overrides, path)  # the truth arm must be a valid arm too
        out["truth"] = overrides
    if "robust" in data and kind in TRUTH_KINDS:
        out["robust"] = check_robust(data["robust"], out)
    return Config(out, path)


# ---------------------------------------------------------------------------------------------
# Truth: the arm the plant runs, when it is not the design.

#: Kinds whose configs may carry a [truth] table.
TRUTH_KINDS = ("rack_arm",)
#: Sections a truth may override: the physical arm, its drive train, its sensors and the rig's
#: effects. The task, the inverse, the loop (the firmware's law and model settings), the
#: plant's discretisation and the SIL settings always come from the design.
TRUTH_SECTIONS = ("beam", "payload", "carriage", "drive", "motor", "sensors", "rig")


def _flatten(table: Mapping[str, Any], where: str, prefix: str = "") -> dict:
    """{"payload": {"mass": 1}} and {"payload.mass": 1} alike -> {"payload.mass": 1}."""
    if not isinstance(table, Mapping):
        raise ConfigError(where, "expected a table of SECTION.FIELD = value")
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, where, name + "."))
        else:
            out[name] = value
    return out


def check_truth(table: Any, schema: Schema | None = None, where: str = "truth") -> dict:
    """A [truth] table checked field by field: dotted names of physical fields (TRUTH_SECTIONS),
    each value by that field's own rule. Returns {dotted name: value}, sorted by name."""
    schema = schema or RACK_ARM
    sections = {s.name: s for s in schema.sections}
    out = {}
    for name, value in _flatten(table, where).items():
        here = f"{where}.{name}"
        sec, _, fname = name.partition(".")
        if not fname or "." in fname:
            raise ConfigError(here, 'expected SECTION.FIELD (e.g. "payload.mass")')
        if sec not in sections:
            raise ConfigError(here, "unknown section")
        if sec not in TRUTH_SECTIONS:
            raise ConfigError(here, "not a physical field: a truth overrides only " + ", ".join(TRUTH_SECTIONS))
        f = sections[sec].fields_by_name.get(fname)
        if f is None:
            raise ConfigError(here, "unknown field")
        out[name] = _check_value(here, f, value)
    return dict(sorted(out.items()))


def _truth_arm(design: Mapping[str, Any], overrides: Mapping[str, Any], path: Path | None) -> Config:
    """The design's fields with `overrides` applied, validated as a config of its own."""
    d = json.loads(json.dumps({k: v for k, v in design.items() if k != "truth"}))
    for name, value in overrides.items():
        sec, _, fname = name.partition(".")
        d.setdefault(sec, {})[fname] = value
    try:
        return Config(validate(d, path).to_dict(), path, overrides)
    except ConfigError as exc:
        raise ConfigError(f"truth: {exc.where}", exc.problem) from None


# ---------------------------------------------------------------------------------------------
# Robust: the uncertainty a Monte Carlo campaign samples (flexarm robust, docs/robust.md).

#: Bounds of the campaign's sizes. Samples: at least one (N <= 0 is no campaign); at most
#: 10 M, beyond which samples.csv (one row per sample and mode) passes a gigabyte. The Latin
#: hypercube: at most 100 000 points, as many as a large campaign's samples. Corners: 2^d runs
#: per mode, so at most 12 uncertain fields with corners on (4096 points). Refinement: each
#: refined point costs 2 d runs per round; 100 points x 20 rounds stays below 50 000 points.
ROBUST_SAMPLES_MAX = 10_000_000
ROBUST_LHS_MAX = 100_000
ROBUST_CORNER_FIELDS_MAX = 12

ROBUST_SETTINGS = Section(
    "robust",
    "The uncertainty of `flexarm robust`'s campaign (docs/robust.md): the settings here, and in "
    "[robust.vary] one distribution (a table of the fields below) per dotted truth field, e.g. "
    '`"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3, relative = true }`. Left out of the '
    "config hash, like [truth].",
    (
        F(
            "samples",
            "int",
            "-",
            "Monte Carlo samples (truth arms) of the campaign (--samples overrides)",
            between(1, ROBUST_SAMPLES_MAX),
            default=1000,
        ),
        F(
            "seed",
            "int",
            "-",
            "seed of the samples: sample i is drawn from a generator of (seed, i) alone",
            between(0, 2**63 - 1),
            default=0,
        ),
        F(
            "corners",
            "bool",
            "",
            "worst-case search: every corner of the box of bounds (2^d points, d <= 12)",
            default=True,
        ),
        F(
            "lhs",
            "int",
            "-",
            "worst-case search: points of a Latin hypercube over the bounds (0: none)",
            between(0, ROBUST_LHS_MAX),
            default=32,
        ),
        F(
            "refine",
            "int",
            "-",
            "worst-case search: the worst points so far refined by a local search (0: none)",
            between(0, 100),
            default=3,
        ),
        F(
            "refine_rounds",
            "int",
            "-",
            "rounds of the local search: a step up and down each parameter, the best kept, the step halved",
            between(0, 20),
            default=3,
        ),
    ),
    optional=True,
)

ROBUST_DIST = Section(
    "robust.vary",
    "One uncertain truth field: its distribution between bounds. A field of type int (rig.latency_steps) "
    "takes the integers lo..hi, uniformly; bool fields cannot vary.",
    (
        F(
            "dist",
            "str",
            "",
            "uniform, normal (truncated to [lo, hi]) or loguniform (needs lo > 0)",
            one_of("uniform", "normal", "loguniform"),
        ),
        F("lo", "float", "field's", "lower bound (a multiple of the design's value when relative)"),
        F("hi", "float", "field's", "upper bound, >= lo"),
        F(
            "mean",
            "float",
            "field's",
            "normal: the mean before truncation, in [lo, hi] (default: their middle)",
            default=float("nan"),
        ),
        F("sd", "float", "field's", "normal: the standard deviation before truncation, > 0", default=float("nan")),
        F("relative", "bool", "", "lo, hi, mean and sd are multiples of the design's value", default=False),
    ),
)


def check_robust(table: Any, design: Mapping[str, Any], schema: Schema | None = None) -> dict:
    """A [robust] table checked against the validated `design` (its fields' values, for relative
    bounds): the settings with defaults filled in, and `vary` as {dotted name: distribution}
    (ROBUST_DIST's fields; mean and sd only for a normal one). `robust_vary` gives the absolute
    bounds."""
    schema = schema or RACK_ARM
    if not isinstance(table, Mapping):
        raise ConfigError("robust", "expected a table")
    settings = {k: v for k, v in table.items() if k != "vary"}
    out = check_table("robust", ROBUST_SETTINGS, settings)
    vary_in = table.get("vary", {})
    if not isinstance(vary_in, Mapping):
        raise ConfigError("robust.vary", "expected a table of dotted field names")
    vary: dict[str, dict] = {}
    for name, dist in _flatten_dists(vary_in).items():
        d = check_table(f"robust.vary.{name}", ROBUST_DIST, dist)
        _absolute(name, d, design, schema, values=False)  # the rules that do not need the design's values
        vary[name] = {k: v for k, v in d.items() if not (isinstance(v, float) and math.isnan(v))}
    if out["corners"] and len(vary) > ROBUST_CORNER_FIELDS_MAX:
        raise ConfigError(
            "robust.corners", f"2^{len(vary)} corners: at most {ROBUST_CORNER_FIELDS_MAX} fields vary with corners on"
        )
    out["vary"] = dict(sorted(vary.items()))
    return out


def robust_vary(cfg: Config) -> dict:
    """The config's [robust.vary] with absolute values: {name: {dist, type, lo, hi[, mean, sd]}}."""
    if "robust" not in cfg:
        return {}
    design = {k: v for k, v in cfg.to_dict().items() if k not in ("truth", "robust")}
    vary = cfg["robust"].to_dict()["vary"]
    return {name: _absolute(name, dict(d), design, SCHEMAS[cfg.kind]) for name, d in vary.items()}


def _absolute(name: str, d: dict, design: Mapping[str, Any], schema: Schema, values: bool = True) -> dict:
    """The distribution `d` of `name` with absolute bounds. With values=False only the rules
    that hold whatever the design's values (a config derived from the design, e.g. the bare arm
    of the inversion, carries the same [robust]); `robust_vary` checks the rest."""
    here = f"robust.vary.{name}"
    sections = {s.name: s for s in schema.sections}
    sec, _, fname = name.partition(".")
    if not fname or "." in fname:
        raise ConfigError(here, 'expected SECTION.FIELD (e.g. "payload.mass")')
    if sec not in sections:
        raise ConfigError(here, "unknown section")
    if sec not in TRUTH_SECTIONS:
        raise ConfigError(here, "not a physical field: a campaign varies only " + ", ".join(TRUTH_SECTIONS))
    f = sections[sec].fields_by_name.get(fname)
    if f is None:
        raise ConfigError(here, "unknown field")
    if f.type not in ("float", "int"):
        raise ConfigError(here, f"a {f.type} field cannot vary")
    mean, sd = d.get("mean", float("nan")), d.get("sd", float("nan"))
    if f.type == "int":
        if d["dist"] != "uniform" or d["relative"]:
            raise ConfigError(here, 'an int field varies only uniformly over integers (dist = "uniform", absolute)')
        if d["lo"] != int(d["lo"]) or d["hi"] != int(d["hi"]):
            raise ConfigError(here, f"an int field's bounds must be integers (got {d['lo']!r}, {d['hi']!r})")
    if d["lo"] > d["hi"]:
        raise ConfigError(f"{here}.lo", f"lo > hi ({d['lo']!r} > {d['hi']!r})")
    if d["dist"] == "normal":
        if math.isnan(sd):
            raise ConfigError(f"{here}.sd", "missing field (a normal distribution needs its sd)")
        if not sd > 0:
            raise ConfigError(f"{here}.sd", f"must be > 0 (got {sd!r})")
    if d["dist"] == "loguniform" and not d["lo"] > 0:
        raise ConfigError(f"{here}.lo", f"a log-uniform distribution needs lo > 0 (got {d['lo']!r})")
    if not values:
        return d
    base = 1.0
    if d["relative"]:
        value = design.get(sec, {}).get(fname)
        if value is None:
            raise ConfigError(here, "relative bounds need the field in the design")
        base = float(value)
        if not base > 0:
            raise ConfigError(here, f"relative bounds need a design value > 0 (got {base!r})")
    out = {"dist": d["dist"], "type": f.type, "lo": d["lo"] * base, "hi": d["hi"] * base}
    if d["dist"] == "loguniform" and not out["lo"] > 0:
        raise ConfigError(f"{here}.lo", f"a log-uniform distribution needs lo > 0 (got {out['lo']!r})")
    if d["dist"] == "normal":
        if math.isnan(sd):
            raise ConfigError(f"{here}.sd", "missing field (a normal distribution needs its sd)")
        if not sd > 0:
            raise ConfigError(f"{here}.sd", f"must be > 0 (got {sd!r})")
        mean = 0.5 * (d["lo"] + d["hi"]) if math.isnan(mean) else mean
        if not d["lo"] <= mean <= d["hi"]:
            raise ConfigError(f"{here}.mean", f"must be in [lo, hi] (got {mean!r})")
        out["mean"], out["sd"] = mean * base, sd * base
    elif not (math.isnan(mean) and math.isnan(sd)):
        raise ConfigError(here, f"mean and sd belong to a normal distribution, not {d['dist']}")
    for bound in ("lo", "hi"):  # the bounds must be values of the field
        _check_value(f"{here}.{bound}", f, int(out[bound]) if f.type == "int" else out[bound])
    return out


def _flatten_dists(table: Mapping[str, Any], prefix: str = "") -> dict:
    """{"payload": {"mass": {dist...}}} and {"payload.mass": {dist...}} alike."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and "dist" not in value and all(isinstance(v, Mapping) for v in value.values()):
            out.update(_flatten_dists(value, name + "."))
        else:
            out[name] = value
    return out


def truth_config(cfg: Config, extra: Mapping[str, Any] | None = None) -> Config:
    """The arm the plant runs: the design `cfg` with its [truth] table and then `extra` (a
    `--truth` file's table, checked with `check_truth`) applied; `cfg` itself when neither
    overrides anything. Its `overrides` name what differs; its hash is not the design's."""
    overrides = {**cfg.truth_table, **dict(extra or {})}
    if not overrides:
        return cfg
    return _truth_arm(cfg.to_dict(), dict(sorted(overrides.items())), cfg.path)


def load_truth(path: str | Path) -> dict:
    """A `--truth` file: a TOML file with one [truth] table and nothing else; its checked
    overrides (whether they make a valid arm is checked against the design by `truth_config`)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(str(path), f"not valid TOML: {exc}") from None
    other = sorted(k for k in data if k != "truth")
    if other or "truth" not in data:
        found = ", ".join(other) if other else "no [truth] table"
        raise ConfigError(str(path), f"a truth file holds one [truth] table and nothing else (found {found})")
    return check_truth(data["truth"], RACK_ARM, where=f"{path}: truth")


# The firmware's COMMAND frame carries +/- 32.767 V (armature_voltage in
# firmware/protocol/flexarm.dbc; test_config checks the two agree): a supply above it could
# not be commanded, and the firmware's boot check refuses such tables.
COMMAND_VOLTS_MAX = 32.767


#: Backlash: the drive's contact mode omega times the plant's sub-step at most this. Measured on
#: the lost motion of a reversal (tests/host/test_rig.py, 0.3 N friction): 1e-8 m off its closed
#: form at omega h = 0.24, 0.4 % of the dead band at 1.08, 1.2 % at 3.4.
BACKLASH_CONTACT_STEP = 1.0


def _rack_arm_cross_checks(c: dict):
    if c["motor"]["supply_voltage"] > COMMAND_VOLTS_MAX:
        raise ConfigError(
            "motor.supply_voltage", f"must be <= {COMMAND_VOLTS_MAX} V (the firmware's COMMAND frame range)"
        )
    task = c["task"]
    if task["end_time"] <= task["move_start"] + task["move_duration"]:
        raise ConfigError(
            "task.end_time", f"must be after the end of the move ({task['move_start'] + task['move_duration']} s)"
        )
    for p in ("inverse", "loop"):
        if c[p]["sample_period"] >= task["end_time"]:
            raise ConfigError(f"{p}.sample_period", "must be shorter than task.end_time")
    drive = c.get("drive")
    if drive is not None:
        m = c["motor"]
        if drive["compliance"] > 0 and m["rotor_inertia"] + m["shaft_inertia"] <= 0:
            raise ConfigError(
                "drive.compliance",
                "a compliant drive needs the motor's inertia (motor.rotor_inertia + motor.shaft_inertia > 0): "
                "the plant makes the motor a body of its own",
            )
        if drive["backlash"] > 0 and drive["compliance"] <= 0:
            raise ConfigError(
                "drive.backlash", "needs drive.compliance > 0 (teeth that close a dead band meet through a spring)"
            )
        if drive["backlash"] > 0:
            # the teeth's contact is decided once per sub-step: its mode (the motor against the
            # carriage alone on the spring) must last a few of them
            r1 = c["carriage"]["pinion_radius"]
            mm = m["rotor_inertia"] / r1**2 + m["shaft_inertia"] / m["shaft_radius"] ** 2
            omega = math.sqrt((1.0 / mm + 1.0 / c["carriage"]["mass"]) / drive["compliance"])
            h = c["loop"]["sample_period"] / c["plant"]["substeps"]
            if omega * h > BACKLASH_CONTACT_STEP:
                need = math.ceil(omega * c["loop"]["sample_period"] / BACKLASH_CONTACT_STEP)
                raise ConfigError(
                    "plant.substeps",
                    f"with drive.backlash the drive's mode ({omega / (2 * math.pi):.0f} Hz) needs at least {need} "
                    f"sub-steps per control step (omega h <= {BACKLASH_CONTACT_STEP})",
                )
    rig = c.get("rig")
    if rig is not None and rig["jitter"] >= c["loop"]["sample_period"]:
        raise ConfigError("rig.jitter", f"must be less than loop.sample_period ({c['loop']['sample_period']} s)")
    _ident_rules(c)


# The IDENT run's work: at most 2^24 steps (the firmware's FA_RUN_STEPS_MAX) and an hour.
IDENT_SECONDS_MAX = 3600.0


def _ident_rules(c: dict):
    """[ident] (its defaults when the section is left out: every table set carries an IDENT
    table) against the loop, the supply and the encoder."""
    section = next(s for s in RACK_ARM.sections if s.name == "ident")
    d = check_table("ident", section, c.get("ident", {}))
    dt = c["loop"]["sample_period"]
    supply = c["motor"]["supply_voltage"]
    if d["f_min"] >= d["f_max"]:
        raise ConfigError("ident.f_min", f"must be below ident.f_max = {d['f_max']:g} Hz")
    if d["f_max"] > 0.25 / dt:
        raise ConfigError(
            "ident.f_max",
            f"must be <= {0.25 / dt:g} Hz, a quarter of the loop rate (the fit models the hold's droop and "
            "its first images, which is enough only there)",
        )
    if d["f_min"] < 1.0 / d["period"]:
        raise ConfigError("ident.f_min", f"must be >= 1/period = {1.0 / d['period']:g} Hz (the first harmonic)")
    rows = d["period"] / dt
    if abs(rows - round(rows)) > 1e-9 * rows:
        raise ConfigError("ident.period", f"must be a whole number of loop periods ({dt:g} s)")
    for key in ("amplitude", "ramp_peak"):
        if d[key] > supply:
            raise ConfigError(f"ident.{key}", f"must be <= motor.supply_voltage = {supply:g} V")
    if d["periods"] < d["settle_periods"] + 2:
        raise ConfigError(
            "ident.periods", f"must be >= settle_periods + 2 = {d['settle_periods'] + 2} (two measured periods)"
        )
    from . import protocol  # the encoder's range is the DBC's (parsed once, on first use)

    count = 2 * math.pi * c["carriage"]["pinion_radius"] / c["sensors"]["encoder_cpr"]
    travel = min(c["loop"]["position_max"], protocol.signal_range("SENSORS", "encoder_counts")[1] * count)
    if d["travel_max"] > travel:
        raise ConfigError("ident.travel_max", f"must be <= {travel:g} m (loop.position_max and the encoder's range)")
    seconds = d["periods"] * d["period"] + d["ramp_pause"] + 4 * d["ramp_peak"] / d["ramp_rate"]
    if seconds > IDENT_SECONDS_MAX or seconds / dt > 2**24:
        raise ConfigError(
            "ident.periods", f"the run takes {seconds:g} s: at most {IDENT_SECONDS_MAX:g} s and 2^24 loop periods"
        )


def _spring_link_cross_checks(c: dict):
    task, link = c["task"], c["link"]
    if task["end_time"] <= task["start"] + task["duration"]:
        raise ConfigError("task.end_time", f"must be after the end of the move ({task['start'] + task['duration']} s)")
    if c["loop"]["sample_period"] >= task["end_time"]:
        raise ConfigError("loop.sample_period", "must be shorter than task.end_time")
    for i in ("1", "2"):
        if link["lc" + i] > link["l" + i]:
            raise ConfigError("link.lc" + i, f"must lie on the part (<= l{i} = {link['l' + i]})")


def _dh_arm_cross_checks(c: dict):
    n = len(c["joint"])
    for where, w in (("load.wrench", c["load"]["wrench"]), ("task.wrench", c["task"]["wrench"])):
        if len(w) != 6:
            raise ConfigError(where, f"expected 6 values (f, m), got {len(w)}")
    if ("schedule" in c) != ("waypoint" in c):
        raise ConfigError("schedule" if "waypoint" in c else "waypoint", "[schedule] and [[waypoint]] go together")
    last = None
    for i, wp in enumerate(c.get("waypoint", ())):
        if len(wp["setpoint"]) != n:
            raise ConfigError(
                f"waypoint[{i}].setpoint", f"expected {n} values (one per joint), got {len(wp['setpoint'])}"
            )
        for key in ("wrench", "wrench_desired"):
            if len(wp[key]) != 6:
                raise ConfigError(f"waypoint[{i}].{key}", f"expected 6 values (f, m), got {len(wp[key])}")
        if last is not None and wp["time"] <= last:
            raise ConfigError(f"waypoint[{i}].time", f"must be after the previous waypoint ({last} s)")
        last = wp["time"]


CROSS_CHECKS: dict[str, Callable[[dict], None]] = {
    "rack_arm": _rack_arm_cross_checks,
    "spring_link": _spring_link_cross_checks,
    "dh_arm": _dh_arm_cross_checks,
}


def load(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(str(path), f"not valid TOML: {exc}") from None
    return validate(data, path)


def markdown_reference() -> str:
    """Field tables of every kind, for docs/config.md (`flexarm config-doc`)."""
    lines = []
    for schema in SCHEMAS.values():
        lines += [f'### kind = "{schema.kind}"', "", schema.doc, ""]
        for s in schema.sections:
            head = f"[[{s.name}]]" if s.repeated else f"[{s.name}]"
            extra = " (optional section)" if s.optional else ""
            lines += [
                f"`{head}`{extra}: {s.doc}",
                "",
                "| field | type | unit | constraint | meaning |",
                "| --- | --- | --- | --- | --- |",
            ]
            for f in s.fields:
                constraint = (f.check.__doc__ or "") if f.check else ""
                if f.default is not None:
                    constraint = (constraint + f"; default {f.default!r}").lstrip("; ")
                lines.append(f"| `{f.name}` | {f.type} | {f.unit or ''} | {constraint} | {f.doc} |")
            lines.append("")
        if schema.kind in TRUTH_KINDS:
            lines += [
                "`[truth]` (optional table): the arm the plant runs when it is not the design: "
                'dotted names of fields of the sections above and values, e.g. `"payload.mass" = 0.065`. '
                "The tables and the firmware's model come from the design; the finite-element plant of the SIL "
                "and of the forward checks (`flexarm simulate`) runs the design with these fields replaced. "
                "Each value is checked by its field's rule and the arm they make by every rule of the kind. "
                "Only the physical sections may be overridden: " + ", ".join(f"[{n}]" for n in TRUTH_SECTIONS) + "; "
                "the task, the inverse, the loop, the plant's discretisation and the SIL settings stay the "
                "design's. The config hash (which the tables carry) leaves [truth] out. `flexarm sil --truth FILE` "
                "and `flexarm simulate --truth FILE` add a file's [truth] table to the config's (its entries win).",
                "",
            ]
            for sec, head in (
                (ROBUST_SETTINGS, "`[robust]` (optional table)"),
                (ROBUST_DIST, "`[robust.vary]` entries"),
            ):
                lines += [
                    f"{head}: {sec.doc}",
                    "",
                    "| field | type | unit | constraint | meaning |",
                    "| --- | --- | --- | --- | --- |",
                ]
                for f in sec.fields:
                    constraint = (f.check.__doc__ or "") if f.check else ""
                    if f.default is not None and not (isinstance(f.default, float) and math.isnan(f.default)):
                        constraint = (constraint + f"; default {f.default!r}").lstrip("; ")
                    elif f.default is not None:
                        constraint = (constraint + "; optional").lstrip("; ")
                    lines.append(f"| `{f.name}` | {f.type} | {f.unit or ''} | {constraint} | {f.doc} |")
                lines.append("")
    return "\n".join(lines)
