"""TOML configuration: one declarative schema per kind of system, strict validation.

Every config file names its `kind` at the top. The schema of that kind lists every section and
field with its type, SI unit, constraint and meaning; docs/config.md is generated from the
same schema (`flexarm config-doc`, `make docs`), so documentation and validation cannot drift.

A bad config raises `ConfigError` naming one field and one problem; the CLI turns it into a
single line on stderr and exit code 2 before any output is written. Every number has a range
(with the reason next to it, `Field.why`) and the rules between fields (`Schema.rules`) keep
the mathematics, the float32 tables and the work of every command bounded: a config that
passes runs every command of its kind to finite results.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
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

import numpy as np


class ConfigError(ValueError):
    """A config that cannot be used. `where` is the dotted field name (or the file)."""

    def __init__(self, where: str, problem: str):
        super().__init__(f"{where}: {problem}")
        self.where = where
        self.problem = problem


# ---------------------------------------------------------------------------------------------
# Constraints: each returns None when the value is fine, else a short phrase. Their `doc()`
# (or __doc__) is the constraint column of `flexarm config-doc`.


def fmt(x) -> str:
    """A number as the docs and messages print it: 1e-05 -> 1e-5, 20000.0 -> 20000."""
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x) if abs(x) < 10**12 else fmt(float(x))
    text = f"{x:.6g}"
    if "e" not in text and x != 0 and not 1e-3 <= abs(x) < 1e5:
        text = f"{x:.5e}"
        mant, _, exp = text.partition("e")
        text = mant.rstrip("0").rstrip(".") + "e" + exp
    return text.replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")


Bound = float | int | Callable[[], float | int] | None


class Range:
    """lo <= v <= hi (an open end excludes the bound; None: unbounded on that side). A bound
    may be a function of nothing, evaluated when used (bounds taken from the DBC or the
    firmware's headers are read at check time, never copied)."""

    def __init__(self, lo: Bound, hi: Bound, lo_open: bool = False, hi_open: bool = False):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    @staticmethod
    def _value(b: Bound):
        return b() if callable(b) else b

    def bounds(self) -> tuple:
        """(lo, hi, lo_open, hi_open), None for an open side: for the tests that generate
        configs over the schema."""
        return self._value(self.lo), self._value(self.hi), self.lo_open, self.hi_open

    def doc(self) -> str:
        a, b, lo_open, hi_open = self.bounds()
        if b is None:
            return ("> " if lo_open else ">= ") + fmt(a)
        if a is None:
            return ("< " if hi_open else "<= ") + fmt(b)
        return f"in {'(' if lo_open else '['}{fmt(a)}, {fmt(b)}{')' if hi_open else ']'}"

    def __call__(self, v) -> str | None:
        a, b, lo_open, hi_open = self.bounds()
        ok = (a is None or (v > a if lo_open else v >= a)) and (b is None or (v < b if hi_open else v <= b))
        return None if ok else "must be " + self.doc()


within = Range
positive = Range(0.0, None, lo_open=True)
nonnegative = Range(0.0, None)
fraction = Range(0.0, 1.0)


def between(lo, hi) -> Range:
    return Range(lo, hi)


def one_of(*choices, renamed: Mapping[str, str] | None = None):
    """One of `choices`; a value of `renamed` (an old name) is refused naming its new one."""
    old = dict(renamed or {})

    def check(v):
        if v in choices:
            return None
        if isinstance(v, str) and v in old:
            return f"{v!r} is now {old[v]!r} (renamed after the method's authors)"
        return "must be one of " + ", ".join(map(repr, choices))

    check.__doc__ = "one of " + ", ".join(choices)
    return check


def constraint_doc(check) -> str:
    if check is None:
        return ""
    doc = getattr(check, "doc", None)
    return doc() if doc is not None else (check.__doc__ or "")


@dataclass(frozen=True)
class Field:
    name: str
    type: str  # "float", "int", "bool", "str", "floats" (list of floats)
    unit: str  # SI unit, "-" for dimensionless, "" for non-numeric
    doc: str
    check: Callable[[Any], str | None] | None = None
    default: Any = None  # None: the field is required
    why: str = ""  # where the range comes from (printed by `flexarm config-doc`)


@dataclass(frozen=True)
class Section:
    name: str
    doc: str
    fields: tuple[Field, ...]
    repeated: bool = False  # [[name]] array of tables (e.g. one per joint)
    optional: bool = False  # the whole section may be left out
    fields_by_name: Mapping[str, Field] = field(init=False, repr=False, compare=False)
    max_items: int = 64  # repeated: at most this many tables

    def __post_init__(self):
        object.__setattr__(self, "fields_by_name", {f.name: f for f in self.fields})


@dataclass(frozen=True)
class Schema:
    kind: str
    doc: str
    sections: tuple[Section, ...]
    rules: tuple[str, ...] = ()  # the rules between fields (cross checks), for the docs


# ---------------------------------------------------------------------------------------------
# Bounds shared by several fields, and the ones taken from the DBC and the firmware headers.

#: Samples of any time grid (inverse, loop, schedule): 8 MiB per float64 column, checked
#: before anything is allocated. The firmware's own limit on table rows (FA_TABLE_MAX_ROWS in
#: firmware/core/tablecheck.h) is larger; a test keeps it so.
MAX_SAMPLES = 2**20
#: Hosono nodes of one inverse (sum over the grid of the series terms per time): each costs
#: about 100 bytes while the transforms are evaluated (about 1.6 GiB at the bound) and the
#: time grows with them (the default config: 2.2e6 nodes).
MAX_HOSONO_NODES = 2**24
#: The line contour (contour = line; auto is the fft line, which bounds its own nodes) sums every
#: node for every time: its work is samples x nodes per refinement, and the nodes it needs to
#: reach its 1e-8 tolerance were measured at about LINE_NODES_PER_HZ_S x bandwidth x max(end
#: time, 1 s) (the default config: 32769 and 65537 nodes for f_c T = 150, 78 s in all).
MAX_LINE_WORK = 2**30
LINE_NODES_PER_HZ_S = 432
#: flexarm.laplace refuses more Hosono terms than this (l <= 2000) plus the Euler terms.
HOSONO_TERMS_MAX = 2000
HOSONO_EULER_TERMS = 20  # beam.inverse_dynamics: m = min(20, terms // 2)
#: Finite-element plant: control steps times sub-steps of one run (each sub-step one
#: matrix-vector product of order 4 x elements).
MAX_PLANT_SUBSTEPS = 2**24
MAX_SUBSTEPS = 1000  # plant.substeps per control step
#: Samples of a dh_arm correction schedule: each is one Gauss-Newton solve, all in one batch;
#: samples x solver.max_iterations bounds its steps (a sample's step took up to 1.4 ms on a
#: 5-joint arm whose steps did not converge: about 3 min at the bound).
MAX_SCHEDULE_SAMPLES = 2**16
MAX_SCHEDULE_WORK = 2**17
SERVO_TIME_CONSTANT_DEFAULT = 0.005  # the dh_arm [sil] servo_time_constant's default
SERVO_PERIODS_MAX = 100  # schedule periods per servo time constant at most: exp(-100) = 3.7e-44 > 0
#: Linear (small-deflection) theory: static deflections below this fraction of the length.
SMALL_DEFLECTION = 0.1
#: Lockstep frames per step: SYNC and SENSORS from the plant, COMMAND and STATUS back.
FRAMES_PER_STEP = 4
#: Acceptance scenarios must inject or drop at least this many frames in expectation.
SCENARIO_EVENTS_MIN = 10
#: Drop scenario: chance that the drops alone make a sensor timeout over the run.
DROP_TIMEOUT_CHANCE = 0.01

ROOT = Path(__file__).resolve().parents[2]


def _dbc_range(message: str, signal: str) -> float:
    from . import protocol

    return protocol.signal_range(message, signal)[1]


def _dbc_range_of(message: str, signal: str):
    """The DBC's maximum of a signal, as a bound evaluated when used."""
    return lambda: _dbc_range(message, signal)


def _dbc_resolution(message: str, signal: str) -> float:
    from . import protocol

    return protocol.resolution(message, signal)


def firmware_constant(name: str, header: str) -> int:
    """An integer #define of the firmware (firmware/core/<header>), read from the source."""
    import re

    text = (ROOT / "firmware" / "core" / header).read_text()
    m = re.search(rf"^#define\s+{name}\s+(\d+)u?\b", text, re.M)
    if m is not None:
        return int(m.group(1))
    m = re.search(rf"^#define\s+{name}\s+\(\s*(\d+)u?\s*<<\s*(\d+)u?\s*\)", text, re.M)
    if m is not None:
        return int(m.group(1)) << int(m.group(2))
    raise RuntimeError(f"{name} not found in firmware/core/{header} (as N or (N << M))")


# The firmware's COMMAND frame carries +/- 32.767 V (armature_voltage in
# firmware/protocol/flexarm.dbc; test_config checks the two agree): a supply above it could
# not be commanded, and the firmware's boot check refuses such tables.
COMMAND_VOLTS_MAX = 32.767


def _codegen_const(name: str):
    """A bound of the firmware's boot check as flexarm.codegen mirrors it (a test compares the two)."""

    def get():
        from . import codegen

        return getattr(codegen, name)

    return get


def min_supply_voltage() -> float:
    """1000 steps of the COMMAND frame's armature_voltage (the DBC's resolution, 1 mV)."""
    return 1000 * _dbc_resolution("COMMAND", "armature_voltage")


def sensor_timeout_steps() -> int:
    return firmware_constant("FA_SENSOR_TIMEOUT_STEPS", "controller.h")


def after_fault_steps() -> int:
    from .sil.harness import AFTER_FAULT_STEPS

    return AFTER_FAULT_STEPS


def samples(end_time: float, period: float) -> float:
    """Samples of the grid 0, period, ..., end_time (a float: it may exceed every integer type)."""
    q = end_time / period
    return math.floor(q + 0.5) + 1.0 if math.isfinite(q) else math.inf


# ---------------------------------------------------------------------------------------------
# Schemas. Add a kind by adding a Schema to SCHEMAS; keep every field documented with its unit,
# and every range with where it comes from (`why`).

F = Field
W = within
RACK_ARM = Schema(
    "rack_arm",
    "A uniform flexible beam clamped on a carriage that a DC motor drives along a rack "
    "(Sasaki & Inooka), with a tip payload and a tip force and moment from the environment.",
    (
        Section(
            "beam",
            "Uniform Euler-Bernoulli beam, clamped at the carriage.",
            (
                F("length", "float", "m", "length l of the beam", W(1e-2, 1e2), why="a 1 cm strip to a 100 m boom"),
                F(
                    "youngs_modulus",
                    "float",
                    "Pa",
                    "Young's modulus E",
                    W(1e5, 1e13),
                    why="soft foam (0.1 MPa) to ten times diamond",
                ),
                F("density", "float", "kg/m^3", "mass density rho", W(1.0, 1e5), why="aerogel to four times osmium"),
                F(
                    "width",
                    "float",
                    "m",
                    "cross-section width (bending is across the thickness)",
                    W(1e-4, 10.0),
                    why="0.1 mm to 10 m",
                ),
                F(
                    "thickness",
                    "float",
                    "m",
                    "cross-section thickness",
                    W(1e-5, 1.0),
                    why="10 um foil to 1 m; and at most length / 10 (Euler-Bernoulli needs a slender beam)",
                ),
                F(
                    "kelvin_voigt",
                    "float",
                    "s",
                    "internal (Kelvin-Voigt) damping c: stress = E(1 + c d/dt) strain",
                    W(0.0, 1.0),
                    why="0 to 1 s; and the first bare mode's damping ratio c w_1 / 2 at most 10",
                ),
            ),
        ),
        Section(
            "payload",
            "Rigid payload at the tip.",
            (
                F(
                    "mass",
                    "float",
                    "kg",
                    "payload mass M_p",
                    W(0.0, 1e5),
                    why="and at most 1000 times the beam's mass (beyond, the beam is a massless spring)",
                ),
                F(
                    "inertia",
                    "float",
                    "kg m^2",
                    "payload rotary inertia J_p about the tip",
                    W(0.0, 1e5),
                    why="and at most 1000 rho A l^3 (the same, for rotation)",
                ),
            ),
        ),
        Section(
            "carriage",
            "Carriage (arm base) on the rack.",
            (
                F(
                    "mass",
                    "float",
                    "kg",
                    "carriage mass M_0",
                    W(0.0, 1e7, lo_open=True),
                    why="up to 10,000 t (a clamp for any beam the ranges allow)",
                ),
                F(
                    "rack_damping",
                    "float",
                    "N s/m",
                    "viscous damping c_s between carriage and rack",
                    W(0.0, 1e6),
                    why="0 (frictionless) to a carriage held in oil",
                ),
                F(
                    "pinion_radius",
                    "float",
                    "m",
                    "pinion radius r_1 (rack travel per motor radian)",
                    W(1e-4, 1.0),
                    why="0.1 mm to 1 m",
                ),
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
                    W(0.0, 1.0),
                    why="at most 1 m/N; and its travel under the task's force within 10 % of the beam length (linear statics)",
                ),
                F(
                    "damping",
                    "float",
                    "N s/m",
                    "viscous damping in the drive's spring (acts while the teeth are in contact)",
                    W(0.0, 1e6),
                    default=0.0,
                    why="0 to a damper that stops a 1 kg carriage in 1 us (m / c); the plant's matrix exponential "
                    "steps any damping exactly",
                ),
                F(
                    "backlash",
                    "float",
                    "m",
                    "total dead band of pinion and rack, as carriage travel (0: none); needs compliance > 0",
                    W(0.0, 0.01),
                    default=0.0,
                    why="up to 10 mm of lost motion (rack drives have 0.01-0.5 mm); and the drive's contact mode "
                    "within the plant's sub-steps",
                ),
            ),
            optional=True,
        ),
        Section(
            "motor",
            "DC motor driving the pinion, armature-voltage input.",
            (
                F(
                    "resistance",
                    "float",
                    "ohm",
                    "armature resistance R",
                    W(1e-3, 1e4),
                    why="a large servo winding (1 mOhm) to a micro motor's (10 kOhm)",
                ),
                F(
                    "inductance",
                    "float",
                    "H",
                    "armature inductance L (used by the SIL plant; 0 neglects it)",
                    W(0.0, 10.0),
                    why="an electrical time constant L/R of seconds at most",
                ),
                F(
                    "torque_constant",
                    "float",
                    "N m/A",
                    "torque constant K_tau",
                    W(1e-6, 1e3),
                    why="micro motors to direct-drive torque motors",
                ),
                F(
                    "back_emf_constant",
                    "float",
                    "V s/rad",
                    "back-EMF constant K_b",
                    W(1e-9, 1e3),
                    why="equal to K_tau in SI for a DC motor; 1e-9 is the no-EMF limit",
                ),
                F(
                    "rotor_inertia",
                    "float",
                    "kg m^2",
                    "rotor inertia J_m1 (reflected through r_1)",
                    W(0.0, 1e3),
                    why="up to large industrial drives",
                ),
                F(
                    "shaft_inertia",
                    "float",
                    "kg m^2",
                    "shaft inertia J_m2 (reflected through r_2)",
                    W(0.0, 1e3),
                    why="up to large industrial drives",
                ),
                F(
                    "shaft_radius",
                    "float",
                    "m",
                    "radius r_2 that reflects the shaft inertia and friction",
                    W(1e-4, 1.0),
                    why="0.1 mm to 1 m",
                ),
                F(
                    "rotor_friction",
                    "float",
                    "N m s",
                    "viscous friction eps_1 of the rotor",
                    W(0.0, 1e3),
                    why="0 (frictionless) to a braked drive",
                ),
                F(
                    "shaft_friction",
                    "float",
                    "N m s",
                    "viscous friction eps_2 of the shaft",
                    W(0.0, 1e3),
                    why="0 (frictionless) to a braked drive",
                ),
                F(
                    "supply_voltage",
                    "float",
                    "V",
                    "drive supply: commands saturate at +/- this",
                    W(min_supply_voltage, COMMAND_VOLTS_MAX),
                    why="within the COMMAND frame's armature_voltage range, and at least 1000 of its steps (the DBC's "
                    "1 mV resolution)",
                ),
                F(
                    "current_limit",
                    "float",
                    "A",
                    "armature current limit of the drive: the largest |i| it delivers (flexarm invert --fastest "
                    "keeps the exact inverse's |i| = |u - K_b omega|/R, with L > 0 through R + L d/dt, within it)",
                    W(1e-3, 1e4),
                    default=5.0,
                    why="1 mA (a micro motor) to 10 kA",
                ),
            ),
        ),
        Section(
            "task",
            "Desired tip motion (Sasaki's bang-bang move) and the tip load from the environment.",
            (
                F(
                    "stroke",
                    "float",
                    "m",
                    "tip travel of the bang-bang move (0: hold the tip still)",
                    W(-100.0, 100.0),
                    why="and within the carriage travel the encoder counts: the DBC's encoder_counts range x 2 pi r_1 / encoder_cpr",
                ),
                F(
                    "move_start",
                    "float",
                    "s",
                    "time the tip move starts",
                    W(0.0, 1e4),
                    why="within the horizon (task.end_time after the move)",
                ),
                F(
                    "move_duration",
                    "float",
                    "s",
                    "duration of the move (half accelerating, half braking)",
                    W(1e-4, 1e4),
                    why="at least 0.1 ms; the band limit's smoothing at most a tenth of it (inverse.bandwidth)",
                ),
                F(
                    "end_time",
                    "float",
                    "s",
                    "end of the computed horizon",
                    W(1e-4, 1e5),
                    why=f"and at most {MAX_SAMPLES} samples on every grid",
                ),
                F(
                    "force_amplitude",
                    "float",
                    "N",
                    "final tip force F along the travel (ramped in)",
                    W(-1e6, 1e6),
                    why="and |F| plus the payload's peak inertial force within the wrist sensor's range (the DBC's tip_force), "
                    "and the static tip deflection under F and M within 10 % of the length (linear statics)",
                ),
                F(
                    "force_onset",
                    "float",
                    "s",
                    "time the tip force starts to rise",
                    W(0.0, 1e5),
                    why="any time (after the horizon: no force)",
                ),
                F(
                    "force_rise",
                    "float",
                    "s",
                    "rise time of the tip force ramp",
                    W(1e-6, 1e5),
                    why="1 us (a step) to 10^5 s",
                ),
                F(
                    "moment_amplitude",
                    "float",
                    "N m",
                    "final tip moment M (ramped in)",
                    W(-1e6, 1e6),
                    why="and |M| within the wrist sensor's range (the DBC's tip_moment)",
                ),
                F(
                    "moment_onset",
                    "float",
                    "s",
                    "time the tip moment starts to rise",
                    W(0.0, 1e5),
                    why="any time (after the horizon: no moment)",
                ),
                F(
                    "moment_rise",
                    "float",
                    "s",
                    "rise time of the tip moment ramp",
                    W(1e-6, 1e5),
                    why="1 us (a step) to 10^5 s",
                ),
            ),
        ),
        Section(
            "inverse",
            "Numerical inverse Laplace transform of the inverse dynamics.",
            (
                F(
                    "sample_period",
                    "float",
                    "s",
                    "output grid step of the computed tables",
                    W(1e-5, 1.0),
                    why=f"10 us to 1 s; at most {MAX_SAMPLES} samples, {MAX_HOSONO_NODES} Hosono nodes and the line "
                    "contour's work bound per inverse",
                ),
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
                F(
                    "hosono_a",
                    "float",
                    "-",
                    "Hosono's parameter a (error ~ e^{-2a})",
                    W(5.0, 20.0),
                    why="bias e^{-2a} below 5e-5 at 5; round-off e^a eps below 1e-7 at 20",
                ),
                F(
                    "terms",
                    "int",
                    "-",
                    "least Hosono series terms per time (lengthened with t to cover "
                    "the band; the fft and line contours choose their own nodes)",
                    W(2 * HOSONO_EULER_TERMS, HOSONO_TERMS_MAX),
                    why=f"the {HOSONO_EULER_TERMS} Euler terms and as many plain ones; flexarm.laplace takes at most "
                    f"{HOSONO_TERMS_MAX} plain terms",
                ),
                F(
                    "bandwidth",
                    "float",
                    "Hz",
                    "band limit f_c of the inverse: the task transforms are multiplied by "
                    "exp((s/2 pi f_c)^2), a Gaussian smoothing of std sqrt(2)/(2 pi f_c) in time (the damped beam's exact "
                    "inverse of a move with jumps in acceleration does not exist without one)",
                    W(1e-3, 1e5),
                    default=50.0,
                    why="at most the inverse grid's Nyquist frequency; smoothing std at most a tenth of the move; at most "
                    "loop.plant_modes bare-beam modes below it; Hosono terms to cover it at most 2000 (contour hosono)",
                ),
            ),
        ),
        Section(
            "loop",
            "Fixed-step closed loop of the firmware (lambda-output inversion).",
            (
                F(
                    "sample_period",
                    "float",
                    "s",
                    "control step",
                    W(_codegen_const("PERIOD_MIN_S"), _codegen_const("PERIOD_MAX_S")),
                    why="the periods the firmware's boot check accepts (FA_PERIOD_MIN_S, FA_PERIOD_MAX_S of tablecheck.h)",
                ),
                F(
                    "lambda",
                    "float",
                    "-",
                    "output point as a fraction of the beam length (0 base, 1 tip)",
                    fraction,
                    why="a point of the beam",
                ),
                F(
                    "modes",
                    "int",
                    "-",
                    "assumed modes in the firmware's model",
                    between(1, 4),
                    why="the MODEL table holds at most 4 modes (FA_MODEL_MAX_N = 5 in firmware/core/fa_tables.h)",
                ),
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
                    W(1e-3, 1e5),
                    default=40.0,
                    why="and w x loop.sample_period at most 0.5 (the poles of a sampled loop)",
                ),
                F(
                    "pd_damping_ratio",
                    "float",
                    "-",
                    "damping ratio of those poles (Kd = 2 zeta w)",
                    W(1e-3, 10.0),
                    default=0.8,
                    why="barely damped to heavily overdamped poles",
                ),
                F(
                    "kalman_force_noise",
                    "float",
                    "N",
                    "Kalman process noise: std of the unmodelled force on the carriage per step",
                    W(1e-9, 1e6),
                    default=0.05,
                    why="between 1e-6 and 1 times the drive's stall force K_tau supply / (R r_1): "
                    "outside, the observer's Riccati equation is ill-conditioned (measured)",
                ),
                F(
                    "kalman_modal_noise",
                    "float",
                    "N",
                    "Kalman process noise: std of the unmodelled generalised force on each mode per step",
                    W(1e-9, 1e6),
                    default=0.01,
                    why="as kalman_force_noise",
                ),
                F(
                    "strain_per_count",
                    "float",
                    "-",
                    "strain gauge resolution: strain per raw count",
                    W(1e-12, 1e-3),
                    default=1e-7,
                    why="finer than any bridge (1e-12) to 0.1 % strain per count",
                ),
                F(
                    "slew_rate",
                    "float",
                    "V/s",
                    "slew limit of the armature voltage command",
                    W(1e-3, 1e9),
                    default=2e4,
                    why="and at least one step of the COMMAND frame (1 mV) per control step",
                ),
                F(
                    "y_err_max",
                    "float",
                    "m",
                    "divergence fault when abs(y_d - y^) exceeds this",
                    W(1e-9, 100.0),
                    default=0.02,
                    why="and at least 10 encoder counts (the estimate's quantisation must not fault)",
                ),
                F(
                    "position_max",
                    "float",
                    "m",
                    "divergence fault when an estimated position-like state (x_b or a modal coordinate) exceeds this",
                    W(1e-9, 1e3),
                    default=1.0,
                    why="and above |task.stroke| (the carriage travels it)",
                ),
                F(
                    "velocity_max",
                    "float",
                    "m/s",
                    "divergence fault when an estimated velocity-like state exceeds this",
                    W(1e-9, 1e4),
                    default=5.0,
                    why="and above the move's peak speed 2 |stroke| / move_duration",
                ),
                F(
                    "plant_modes",
                    "int",
                    "-",
                    "modes of the many-mode plant of the host's closed-loop pre-check",
                    between(2, 40),
                    default=12,
                    why="a many-mode plant of 2 to 40 modes; the bare-beam modes below inverse.bandwidth must be "
                    "among them",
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
                    why="a mesh of at least 20 elements; above 100 its stiff top modes cost double-precision accuracy",
                ),
                F(
                    "substeps",
                    "int",
                    "-",
                    "exact (matrix-exponential) sub-steps per control step; friction, current limit and "
                    "backlash are decided at the start of each (docs/rig.md)",
                    between(1, MAX_SUBSTEPS),
                    why=f"and control steps x substeps at most {MAX_PLANT_SUBSTEPS}",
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
                    W(4, 2**30),
                    why="one line in quadrature to a 30-bit absolute encoder",
                ),
                F(
                    "strain_noise",
                    "float",
                    "-",
                    "standard deviation of the root strain gauge reading",
                    W(0.0, 1e-2),
                    why="and at most the gauge's range (the DBC's root_strain_raw x loop.strain_per_count)",
                ),
                F(
                    "force_noise",
                    "float",
                    "N",
                    "standard deviation of the wrist force reading",
                    W(0.0, _dbc_range_of("SENSORS", "tip_force")),
                    why="at most the wrist sensor's range (the DBC's tip_force)",
                ),
                F(
                    "moment_noise",
                    "float",
                    "N m",
                    "standard deviation of the wrist moment reading",
                    W(0.0, _dbc_range_of("SENSORS", "tip_moment")),
                    why="at most the wrist sensor's range (the DBC's tip_moment)",
                ),
                F(
                    "seed",
                    "int",
                    "-",
                    "seed of the noise generator: equal seeds give equal runs",
                    W(0, 2**63 - 1 - 1000),
                    why="a 64-bit seed (the scenarios add up to 202)",
                ),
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
                    W(0.0, 1e6),
                    default=0.0,
                    why="and the breakaway friction F_s at most the drive's stall force K_tau supply / (R r_1): "
                    "above it the carriage never moves and no run means anything",
                ),
                F(
                    "static_friction_ratio",
                    "float",
                    "-",
                    "static (breakaway) friction as a multiple of coulomb_friction: F_s = ratio F_c",
                    W(1.0, 10.0),
                    default=1.0,
                    why="breakaway friction is at least the kinetic one; dry metal contacts stay below 2",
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
                    W(-0.5, 0.5),
                    default=0.0,
                    why="up to half the travel either way: the reading keeps the motion's sign (1 + error > 0)",
                ),
                F(
                    "strain_gain_error",
                    "float",
                    "-",
                    "relative gain error of the strain gauge: it reads (1 + this) times the strain, plus its offset",
                    W(-0.5, 0.5),
                    default=0.0,
                    why="up to half the strain either way: the reading keeps the strain's sign (1 + error > 0)",
                ),
                F(
                    "strain_offset",
                    "float",
                    "-",
                    "offset of the strain gauge reading (an unbalanced bridge)",
                    W(-1e-3, 1e-3),
                    default=0.0,
                    why="1000 microstrain, about the elastic limit of spring steel: a larger offset is a broken bridge",
                ),
                F(
                    "force_offset",
                    "float",
                    "N",
                    "offset of the wrist sensor's force reading",
                    W(lambda: -_dbc_range("SENSORS", "tip_force"), _dbc_range_of("SENSORS", "tip_force")),
                    default=0.0,
                    why="within the wrist sensor's range (SENSORS tip_force in the DBC): a larger offset only "
                    "saturates every reading",
                ),
                F(
                    "moment_offset",
                    "float",
                    "N m",
                    "offset of the wrist sensor's moment reading",
                    W(lambda: -_dbc_range("SENSORS", "tip_moment"), _dbc_range_of("SENSORS", "tip_moment")),
                    default=0.0,
                    why="within the wrist sensor's range (SENSORS tip_moment in the DBC): a larger offset only "
                    "saturates every reading",
                ),
                F(
                    "latency_steps",
                    "int",
                    "-",
                    "the firmware gets the SENSORS reading of this many control steps ago",
                    W(0, 64),
                    default=0,
                    why="what the C plant buffers (SIL_LATENCY_MAX in firmware/sil/plant_step.h)",
                ),
                F(
                    "jitter",
                    "float",
                    "s",
                    "real-time runs: each SENSORS frame leaves up to this late (uniform, seeded from sensors.seed); "
                    "less than loop.sample_period",
                    W(0.0, 1.0),
                    default=0.0,
                    why="and less than loop.sample_period: a frame later than a period is a dropped one",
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
                    W(1e-3, 10.0),
                    default=0.5,
                    why="at most 10 s: 20 silent steps end a dead run, within 200 s of wall time",
                ),
                F(
                    "tip_rms_bound",
                    "float",
                    "-",
                    "bound on the RMS tip error, as a fraction of the stroke",
                    W(1e-4, 0.5),
                    default=0.02,
                    why="at most half the RMS error of a run in which the arm does not move (at most 1 per stroke; for the "
                    "config's own task in flexarm check and sil), so that such a run fails",
                ),
                F(
                    "unstable_lambda",
                    "float",
                    "-",
                    "lambda of the unstable scenario (above lambda0, run with allow_unstable)",
                    W(0.0, 1.0, lo_open=True),
                    default=0.55,
                    why="lambda = 0 is minimum phase; above lambda0 of the loop.modes-mode model in flexarm check and sil, "
                    "so that there is a divergence to check",
                ),
                F(
                    "divergence_steps_max",
                    "int",
                    "-",
                    "unstable scenario: the divergence fault must come within this many running steps",
                    W(1, MAX_SAMPLES),
                    default=2000,
                    why="at most the longest grid: the run ends with the task anyway",
                ),
                F(
                    "fault_zero_steps",
                    "int",
                    "-",
                    "after a fault the command must be 0 V within this many steps",
                    W(1, lambda: after_fault_steps() // 2),
                    default=3,
                    why="at most half the steps the SIL harness runs after a fault (AFTER_FAULT_STEPS), so that the 0 V is "
                    "seen on the rest",
                ),
                F(
                    "drop_fraction",
                    "float",
                    "-",
                    "fraction of SENSORS frames dropped in the drop scenario",
                    W(0.0, 0.1, lo_open=True),
                    default=0.01,
                    why="dropping all is a sensor timeout at once, which the scenario accepts; in flexarm check and sil: at "
                    "least 10 drops expected over the task and below 1 % chance of FA_SENSOR_TIMEOUT_STEPS drops in a "
                    "row, so that the run tests riding through drops",
                ),
                F(
                    "drop_error_factor",
                    "float",
                    "-",
                    "drop scenario: RMS tip error at most this times the nominal one (else a clean sensor-timeout fault)",
                    W(1.0, 1e3),
                    default=2.0,
                    why="at least 1; this times tip_rms_bound at most half the error of a run that does not move (flexarm "
                    "check and sil)",
                ),
                F(
                    "stop_time",
                    "float",
                    "s",
                    "plant-stop scenario: task time at which the plant node goes silent",
                    W(0.0, 1e5, lo_open=True),
                    default=1.0,
                    why="the stop plus stop_fault_time within the task (flexarm check and sil)",
                ),
                F(
                    "stop_fault_time",
                    "float",
                    "s",
                    "plant-stop scenario: the sensor-timeout fault must come within this wall time",
                    W(0.0, 1e5, lo_open=True),
                    default=0.5,
                    why="at least the firmware's sensor timeout, FA_SENSOR_TIMEOUT_STEPS + 1 control steps (flexarm check "
                    "and sil)",
                ),
                F(
                    "garbage_per_step",
                    "float",
                    "-",
                    "garbage scenario: mean number of invalid frames injected per step",
                    W(0.0, float(FRAMES_PER_STEP), lo_open=True),
                    default=0.5,
                    why=f"at most the {FRAMES_PER_STEP} frames of a lockstep step; at least 10 frames over the "
                    "task (flexarm check and sil)",
                ),
                F(
                    "realtime_miss_fraction",
                    "float",
                    "-",
                    "realtime scenario on a native bus: bound on deadline misses per step (a VM run reports them)",
                    W(0.0, 0.01),
                    default=0.0,
                    why="at most one miss in 100 steps: above, the run is not real time",
                ),
                F(
                    "vm_cpus",
                    "int",
                    "-",
                    "CPUs of the throwaway VM (TCG) when the host kernel has no CAN",
                    between(1, 4),
                    default=1,
                    why="a VM of at most 4 emulated CPUs (the run itself uses one)",
                ),
                F(
                    "vm_memory",
                    "int",
                    "MiB",
                    "memory of the throwaway VM",
                    between(256, 2048),
                    default=1024,
                    why="enough for the guest kernel and Python, at most 2 GiB of the host's memory",
                ),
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
                F(
                    "f_min",
                    "float",
                    "Hz",
                    "lowest excited frequency",
                    W(0.01, 100.0),
                    default=0.5,
                    why="and below f_max and at least 1/period, the multisine's first harmonic",
                ),
                F(
                    "f_max",
                    "float",
                    "Hz",
                    "highest excited frequency",
                    W(0.1, 1000.0),
                    default=60.0,
                    why="and at most a quarter of the loop rate: the fit models the hold's droop and its first images, "
                    "which is enough only there",
                ),
                F(
                    "lines",
                    "int",
                    "-",
                    "excited lines, log-spaced from f_min to f_max (harmonics of 1/period; repeats merge)",
                    W(2, 2000),
                    default=100,
                    why="two lines at least for a fit; beyond period x f_max harmonics the lines merge",
                ),
                F(
                    "period",
                    "float",
                    "s",
                    "period of the multisine: its frequency resolution is 1/period",
                    W(0.5, 20.0),
                    default=10.0,
                    why="and a whole number of loop periods: the IDENT table holds one period (at most 2e6 rows at the "
                    "shortest loop period, within the firmware's table size)",
                ),
                F(
                    "amplitude",
                    "float",
                    "V",
                    "peak armature voltage of the multisine",
                    W(0.01, COMMAND_VOLTS_MAX),
                    default=1.5,
                    why="at least 10 COMMAND steps (the DBC's 1 mV) and at most motor.supply_voltage",
                ),
                F(
                    "periods",
                    "int",
                    "-",
                    "multisine periods played (the first settle_periods are the transient)",
                    W(2, 100),
                    default=5,
                    why="and at least settle_periods + 2 (two measured periods); the whole run at most an hour and "
                    "2^24 loop periods",
                ),
                F(
                    "settle_periods",
                    "int",
                    "-",
                    "leading periods flexarm identify leaves out (the response settles into its period)",
                    W(0, 10),
                    default=1,
                    why="and at most periods - 2",
                ),
                F(
                    "hold_bandwidth",
                    "float",
                    "Hz",
                    "bandwidth of the hold on the encoder (its closed-loop pole on the design's rigid carriage)",
                    W(1e-3, 10.0),
                    default=0.1,
                    why="1 mHz to 10 Hz: a weak hold, below the excited band it would otherwise shape",
                ),
                F(
                    "travel_max",
                    "float",
                    "m",
                    "divergence fault when the carriage moves farther than this from its start",
                    W(1e-6, 100.0),
                    default=0.15,
                    why="and at most loop.position_max and the encoder's range (the DBC's encoder_counts)",
                ),
                F(
                    "ramp_peak",
                    "float",
                    "V",
                    "peak of the friction ramp after the multisine (0 V, up, down through 0, back; 0: no ramp)",
                    W(0.0, COMMAND_VOLTS_MAX),
                    default=0.3,
                    why="and at most motor.supply_voltage",
                ),
                F(
                    "ramp_rate",
                    "float",
                    "V/s",
                    "slope of the friction ramp",
                    W(1e-4, 100.0),
                    default=0.1,
                    why="and the ramp's 4 ramp_peak / ramp_rate within the run's hour",
                ),
                F(
                    "ramp_pause",
                    "float",
                    "s",
                    "0 V (the hold alone) between the multisine and the ramp, while the beam's vibration decays",
                    W(0.0, 60.0),
                    default=8.0,
                    why="up to a minute, within the run's hour",
                ),
            ),
            optional=True,
        ),
    ),
    rules=(
        "`task.end_time` after the end of the move; both sample periods shorter than it, and at most "
        f"{MAX_SAMPLES} samples on each grid.",
        "`beam.thickness` at most `length` / 10: Euler-Bernoulli theory needs a slender beam.",
        "`payload.mass` at most 1000 beam masses, `payload.inertia` at most 1000 rho A l^3.",
        "`beam.kelvin_voigt`: the first bare mode's damping ratio c w_1 / 2 at most 10.",
        "`inverse.bandwidth` at most the Nyquist frequency of `inverse.sample_period`; at most `loop.plant_modes` "
        "bare-beam modes below it "
        "(the plants must hold every mode the inverse excites); with contour hosono, the Hosono terms "
        f"that cover it at t = end_time at most {HOSONO_TERMS_MAX} + the Euler terms, and at most "
        f"{MAX_HOSONO_NODES} Hosono nodes over the grid; with contour line, samples x "
        f"{LINE_NODES_PER_HZ_S} x bandwidth x max(end_time, 1 s) at most {MAX_LINE_WORK} (the line contour's "
        "work): memory and time of the inverse.",
        "`task.stroke` within the carriage travel the encoder counts (the DBC's `encoder_counts` range x "
        "2 pi r_1 / `encoder_cpr`).",
        "`task.force_amplitude` within the DBC's `tip_force` range, `task.moment_amplitude` within `tip_moment`; "
        "the static tip deflection "
        "F l^3 / 3EI + M l^2 / 2EI and the drive's yield `compliance` |F| each at most 10 % of the length.",
        "`loop.kalman_force_noise` and `kalman_modal_noise` between 1e-6 and 1 times the drive's stall force "
        "K_tau supply / (R r_1) (the observer's Riccati equation is ill-conditioned outside, measured); "
        "the rig's breakaway friction `rig.coulomb_friction` x `static_friction_ratio` at most that stall force.",
        "[ident] (its defaults when the section is left out): `f_min` < `f_max` <= a quarter of the loop rate, "
        "`f_min` >= 1/`period`, `period` a whole number of loop periods, `amplitude` and `ramp_peak` <= "
        "`motor.supply_voltage`, `periods` >= `settle_periods` + 2, `travel_max` within `loop.position_max` and the "
        "encoder's range, the whole run at most an hour and 2^24 loop periods.",
        "`loop.slew_rate` x `loop.sample_period` at least one COMMAND step (the DBC's 1 mV); `y_err_max` at "
        "least 10 encoder counts; `pd_natural_frequency` x `sample_period` at most 0.5.",
        "The move's duration against the rest, checked by the commands that run the task as configured (check, "
        "invert, tables, simulate, sil; not on `invert --fastest`'s candidate durations): the band limit's "
        "smoothing std sqrt(2) / (2 pi `inverse.bandwidth`) at most `move_duration` / 10; |`force_amplitude`| "
        "plus the payload's peak inertial force M_p 4 |stroke| / move_duration^2 within the DBC's `tip_force` "
        "range; `loop.position_max` above |stroke|; `loop.velocity_max` above 2 |stroke| / move_duration.",
        f"`plant.substeps` x control steps at most {MAX_PLANT_SUBSTEPS}; `sensors.strain_noise` at most the "
        "gauge's range (the DBC's `root_strain_raw` x `loop.strain_per_count`).",
        "[sil], checked by `flexarm check` and `flexarm sil` (which applies them to the section's defaults too): "
        "a nonzero `task.stroke`; `tip_rms_bound` and `tip_rms_bound` x `drop_error_factor` at most half the RMS "
        "tip error (per stroke) of a run in which the arm does not move; `unstable_lambda` above lambda0 of the "
        "firmware's model; `drop_fraction` and `garbage_per_step` at least 10 events over the task, and task steps "
        "x drop_fraction^FA_SENSOR_TIMEOUT_STEPS at most 0.01; `stop_fault_time` at least FA_SENSOR_TIMEOUT_STEPS "
        "+ 1 control steps and `stop_time` + `stop_fault_time` within the task.",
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
                F("l1", "float", "m", "length of part 1 (hub to spring)", W(1e-3, 1e2), why="1 mm to 100 m"),
                F("l2", "float", "m", "length of part 2 (spring to tip)", W(1e-3, 1e2), why="1 mm to 100 m"),
                F(
                    "lc1",
                    "float",
                    "m",
                    "centre of mass of part 1, from the hub",
                    W(0.0, 1e2),
                    why="on the part (<= l1)",
                ),
                F(
                    "lc2",
                    "float",
                    "m",
                    "centre of mass of part 2, from the spring",
                    W(1e-6, 1e2),
                    why="on the part (<= l2) and off the spring, at least 1 um: lambda0 = (I2 + m2 lc2^2) / (m2 l2 lc2)",
                ),
                F("m1", "float", "kg", "mass of part 1", W(1e-6, 1e5), why="1 mg to 100 t"),
                F("m2", "float", "kg", "mass of part 2 (payload included)", W(1e-6, 1e5), why="1 mg to 100 t"),
                F(
                    "I1",
                    "float",
                    "kg m^2",
                    "inertia of part 1 about its centre of mass",
                    W(0.0, 1e6),
                    why="a point mass (0) to a 100 t part of 3 m radius",
                ),
                F(
                    "I2",
                    "float",
                    "kg m^2",
                    "inertia of part 2 about its centre of mass",
                    W(0.0, 1e6),
                    why="a point mass (0) to a 100 t part of 3 m radius",
                ),
            ),
        ),
        Section(
            "joint",
            "Hub friction and the spring.",
            (
                F(
                    "motor_friction",
                    "float",
                    "N m s/rad",
                    "viscous friction f1 at the motor axis",
                    W(0.0, 1e6),
                    why="0 (frictionless) to a braked hub",
                ),
                F(
                    "spring_stiffness",
                    "float",
                    "N m/rad",
                    "torsional spring constant K",
                    W(1e-6, 1e9),
                    why="and the spring's frequency times loop.sample_period at most 0.5 (the RK2 step resolves it)",
                ),
                F(
                    "spring_damping",
                    "float",
                    "N m s/rad",
                    "viscous damping f2 in the spring",
                    W(0.0, 1e6),
                    why="0 (lossless) to a spring in oil",
                ),
            ),
        ),
        Section(
            "task",
            "Bang-bang acceleration move of the output angle y.",
            (
                F(
                    "accel",
                    "float",
                    "rad/s^2",
                    "acceleration of the first half (the second half brakes with -accel)",
                    W(-1e4, 1e4),
                    why="and the travel accel duration^2 / 4 at most one turn",
                ),
                F(
                    "start",
                    "float",
                    "s",
                    "time the move starts",
                    W(0.0, 1e4),
                    why="within the horizon (end_time after the move)",
                ),
                F(
                    "duration",
                    "float",
                    "s",
                    "duration of the move",
                    W(1e-4, 1e4),
                    why="and at least 10 integration steps",
                ),
                F(
                    "end_time",
                    "float",
                    "s",
                    "end of the simulated horizon",
                    W(1e-4, 1e5),
                    why=f"and at most {MAX_SAMPLES} steps",
                ),
            ),
        ),
        Section(
            "loop",
            "Output choice, integration and the closed loop.",
            (
                F(
                    "lambda",
                    "float",
                    "-",
                    "output point as a fraction of part 2 (0 the spring, 1 the tip)",
                    fraction,
                    why="a point of part 2",
                ),
                F(
                    "sample_period",
                    "float",
                    "s",
                    "integration step (De Luca, Lucibello & Ulivi's RK2 at 1 ms)",
                    W(1e-6, 1.0),
                    why="1 us to 1 s",
                ),
                F(
                    "pd_natural_frequency",
                    "float",
                    "rad/s",
                    "natural frequency of the PD poles on y",
                    W(1e-3, 1e5),
                    why="and w x loop.sample_period at most 0.5",
                ),
                F(
                    "pd_damping_ratio",
                    "float",
                    "-",
                    "damping ratio of the PD poles",
                    W(1e-3, 10.0),
                    why="barely damped to heavily overdamped poles",
                ),
                F(
                    "allow_unstable",
                    "bool",
                    "",
                    "allow lambda >= lambda0 (the run then diverges; for De Luca, Lucibello & Ulivi's instability figure)",
                ),
                F(
                    "divergence_bound",
                    "float",
                    "-",
                    "stop the run when abs(u) (N m) or the max-norm of the state exceeds this",
                    W(1e-6, 1e12),
                    default=1e3,
                    why="1e-6 to 1e12: far below the float range, so the stop comes before an overflow",
                ),
            ),
        ),
    ),
    rules=(
        "`task.end_time` after the end of the move; `loop.sample_period` shorter than it, at most "
        f"{MAX_SAMPLES} steps; `task.duration` at least 10 steps.",
        "`link.lc1` <= `l1`, `link.lc2` <= `l2`; |`accel`| duration^2 / 4 at most one turn.",
        "`loop.pd_natural_frequency` and the spring mode sqrt(K (1/J1 + 1/J2)) (J2 = I2 + m2 lc2^2, "
        "J1 = I1 + m1 lc1^2 + m2 l1^2) times `loop.sample_period` at most 0.5.",
    ),
)

ANGLE_MAX = 4 * math.pi  # two turns either way
DH_LENGTH_MAX = 1e2  # m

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
                F(
                    "a",
                    "float",
                    "m",
                    "DH link length a_i (the flexible beam)",
                    W(0.0, DH_LENGTH_MAX),
                    why="0 (no flexible part) to a 100 m boom",
                ),
                F(
                    "alpha",
                    "float",
                    "rad",
                    "DH twist alpha_i about x_i",
                    W(-ANGLE_MAX, ANGLE_MAX),
                    why="two turns either way",
                ),
                F(
                    "d",
                    "float",
                    "m",
                    "DH offset d_i along z_{i-1} (fixed part for a prismatic joint)",
                    W(-DH_LENGTH_MAX, DH_LENGTH_MAX),
                    why="100 m either way",
                ),
                F(
                    "theta",
                    "float",
                    "rad",
                    "DH angle offset theta_i about z_{i-1} (fixed part for a revolute joint)",
                    W(-ANGLE_MAX, ANGLE_MAX),
                    why="two turns either way",
                ),
                F(
                    "setpoint",
                    "float",
                    "rad or m",
                    "encoder set-point q_i before correction (added to theta_i or d_i)",
                    W(-DH_LENGTH_MAX, DH_LENGTH_MAX),
                    default=0.0,
                    why="two turns (revolute) or 100 m (prismatic) either way",
                ),
                F(
                    "compliance",
                    "float",
                    "rad/(N m) or m/N",
                    "joint compliance k_c: deflection per joint torque (force); 0 is rigid",
                    W(0.0, 1.0),
                    why="at most 1 per N m (N); and the joint's deflection under the largest load within 0.1 rad "
                    "(0.1 a_i for a prismatic joint): linear statics",
                ),
                F(
                    "axial_stiffness",
                    "float",
                    "N",
                    "link EA",
                    W(1.0, 1e13),
                    why="a rubber cord (1 N) to a steel column of 2 m radius",
                ),
                F(
                    "bending_stiffness_y",
                    "float",
                    "N m^2",
                    "link EJ_y, bending about y_i (deflection along z_i)",
                    W(1e-6, 1e12),
                    why="and the link's deflection under the largest load within 10 % of a_i (linear statics)",
                ),
                F(
                    "bending_stiffness_z",
                    "float",
                    "N m^2",
                    "link EJ_z, bending about z_i (deflection along y_i)",
                    W(1e-6, 1e12),
                    why="and the link's deflection under the largest load within 10 % of a_i (linear statics)",
                ),
                F(
                    "torsional_stiffness",
                    "float",
                    "N m^2",
                    "link GJ_o, twist about x_i",
                    W(1e-6, 1e12),
                    why="and the link's twist under the largest load within 0.1 rad (linear statics)",
                ),
            ),
            repeated=True,
            max_items=32,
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
                    W(-1e9, 1e9),
                    why="each within 1e9 (and see the linear statics rules)",
                ),
            ),
        ),
        Section(
            "task",
            "Wanted base wrench.",
            (
                F(
                    "wrench",
                    "floats",
                    "N, N m",
                    "^B w_d = (f, m) in the base frame, about the base origin",
                    W(-1e9, 1e9),
                    why="each within 1e9",
                ),
            ),
        ),
        Section(
            "solver",
            "Set-point correction: V = e^T P e / 2 with P = diag(1/F^2 (3x), 1/M^2 (3x)).",
            (
                F(
                    "method",
                    "str",
                    "",
                    "default (Gauss-Newton) or bicchi (Bicchi & Melchiorri's steepest descent with adaptive gain)",
                    one_of("default", "bicchi", renamed={"seed": "bicchi"}),
                    default="default",
                ),
                F(
                    "force_scale",
                    "float",
                    "N",
                    "force F that counts as one unit of error in P",
                    W(1e-6, 1e9),
                    default=1.0,
                    why="1 uN to 1 GN per unit of error",
                ),
                F(
                    "moment_scale",
                    "float",
                    "N m",
                    "moment M that counts as one unit of error in P",
                    W(1e-6, 1e9),
                    default=1.0,
                    why="1 uN m to 1 GN m per unit of error",
                ),
                F(
                    "length_scale",
                    "float",
                    "m",
                    "prismatic travel that counts like one radian in joint-space steps",
                    W(1e-6, 1e3),
                    default=1.0,
                    why="1 um to 1 km per radian",
                ),
                F(
                    "tolerance",
                    "float",
                    "-",
                    "default method: stop when V < this",
                    W(1e-30, 1.0),
                    default=1e-12,
                    why="below 1e-30 the error is rounding (V of unit scales in double)",
                ),
                F(
                    "max_iterations",
                    "int",
                    "-",
                    "default method: iteration limit",
                    W(1, 1000),
                    default=20,
                    why="Gauss-Newton converges in a few steps or not at all",
                ),
                F(
                    "secondary",
                    "str",
                    "",
                    "default method: which solution of a redundant task: none (end of "
                    "minimum-norm steps) or nearest (nearest to the encoder set-points; SQP after the "
                    "minimum-norm steps, 10-20 iterations in all on Bicchi & Melchiorri's examples)",
                    one_of("none", "nearest"),
                    default="none",
                ),
                F(
                    "bicchi_tolerance",
                    "float",
                    "-",
                    "bicchi method: stop when V < this (Bicchi & Melchiorri's 1e-6)",
                    W(1e-30, 1.0),
                    default=1e-6,
                    why="below 1e-30 the error is rounding (V of unit scales in double)",
                ),
                F(
                    "bicchi_max_iterations",
                    "int",
                    "-",
                    "bicchi method: iteration limit",
                    W(1, 10**5),
                    default=100000,
                    why="bounds the work at Bicchi & Melchiorri's own 100000 steps (tens of seconds for 5 joints when they do not "
                    "converge)",
                ),
                F(
                    "bicchi_max_step",
                    "float",
                    "rad",
                    "bicchi method: S_n limits every joint step to this",
                    W(1e-9, math.pi),
                    default=0.017453292519943295,
                    why="at most half a turn",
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
                    W(1e-6, 1e4),
                    why=f"and at most {MAX_SCHEDULE_SAMPLES} samples (each one solve, all in one batch), samples x "
                    f"solver.max_iterations at most {MAX_SCHEDULE_WORK}",
                ),
                F(
                    "tracking_error_max_rad",
                    "float",
                    "rad",
                    "serial-arm firmware: a revolute joint's encoder farther than this from its "
                    "set-point faults the run (divergence); no table row may step by more",
                    W(1e-6, math.pi),
                    default=0.01,
                    why="from about the float32 resolution of a set-point of two turns (9.5e-7 rad) to half a turn: "
                    "a wider bound checks nothing",
                ),
                F(
                    "tracking_error_max_m",
                    "float",
                    "m",
                    "the same for a prismatic joint",
                    W(1e-5, 1.0),
                    default=0.001,
                    why="from about the float32 resolution of a set-point of 100 m (7.6e-6 m) to 1 m",
                ),
            ),
            optional=True,
        ),
        Section(
            "waypoint",
            "Schedule points, in time order: nominal set-points and wrenches.",
            (
                F(
                    "time",
                    "float",
                    "s",
                    "time of the waypoint",
                    W(0.0, 1e6),
                    why="up to 11 days (the schedule's samples are bounded too)",
                ),
                F(
                    "setpoint",
                    "floats",
                    "rad or m",
                    "nominal encoder set-points, one per joint",
                    W(-DH_LENGTH_MAX, DH_LENGTH_MAX),
                    why="as [[joint]] setpoint",
                ),
                F("wrench", "floats", "N, N m", "^E w at this time", W(-1e9, 1e9), why="as [load] wrench"),
                F("wrench_desired", "floats", "N, N m", "^B w_d at this time", W(-1e9, 1e9), why="as [task] wrench"),
            ),
            repeated=True,
            optional=True,
            max_items=4096,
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
                    W(1e-6, 10.0),
                    default=SERVO_TIME_CONSTANT_DEFAULT,
                    why="and at least schedule.sample_period / 100: the lag's exact discretisation exp(-T / tau) "
                    "stays above zero (a faster servo follows within a period anyway)",
                ),
            ),
            optional=True,
        ),
    ),
    rules=(
        "`load.wrench`, `task.wrench`, `waypoint.wrench` and `wrench_desired`: 6 values; one waypoint set-point "
        "per joint; waypoint times increasing; [schedule] and [[waypoint]] together, at most "
        f"{MAX_SCHEDULE_SAMPLES} schedule samples and samples x `solver.max_iterations` at most {MAX_SCHEDULE_WORK}.",
        "Revolute set-points within two turns.",
        f"`sil.servo_time_constant` at least `schedule.sample_period` / {SERVO_PERIODS_MAX} (with its default when "
        "the [sil] section is left out).",
        "Linear statics: with the largest force |f| and moment |m| of [load] and [[waypoint]] at the largest "
        "lever arm L the chain can have (the sum of every a_i, |d_i| and prismatic set-point), M = |m| + |f| L; "
        "every link's bending M a^2 / 2EJ + |f| a^3 / 3EJ at most 10 % of a (each EJ), its twist M a / GJ "
        "and every revolute joint's k_c M at most 0.1 rad, every prismatic joint's k_c |f| at most 0.1 max(L, 1 m).",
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


def _show(value: Any) -> str:
    """A bad value for a message: short, one line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_value(where: str, f: Field, value: Any, ranges: bool = True):
    if f.type == "bool":
        if not isinstance(value, bool):
            raise ConfigError(where, f"expected true or false, got {_show(value)}")
        return value
    if f.type == "str":
        if not isinstance(value, str):
            raise ConfigError(where, f"expected a string, got {_show(value)}")
    elif f.type == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(where, f"expected an integer, got {_show(value)}")
    elif f.type == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(where, f"expected a number, got {_show(value)}")
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise ConfigError(where, f"must be finite, got {_show(value)}") from None
        if not math.isfinite(value):
            raise ConfigError(where, f"must be finite, got {_show(value)}")
    elif f.type == "floats":
        if not isinstance(value, list) or not value:
            raise ConfigError(where, f"expected a non-empty list of numbers, got {_show(value)}")
        if len(value) > 64:
            raise ConfigError(where, f"expected at most 64 numbers, got {len(value)}")
        out = []
        for i, v in enumerate(value):
            ok = not isinstance(v, bool) and isinstance(v, (int, float))
            if ok:
                try:
                    v = float(v)
                except OverflowError:
                    ok = False
            if not ok or not math.isfinite(v):
                raise ConfigError(f"{where}[{i}]", f"expected a finite number, got {_show(v)}")
            out.append(v)
        value = out
    else:  # pragma: no cover - schema bug
        raise AssertionError(f"unknown field type {f.type}")
    if f.check is not None and (ranges or f.type == "str"):
        if f.type == "floats":
            for i, v in enumerate(value):
                problem = f.check(v)
                if problem:
                    raise ConfigError(f"{where}[{i}]", f"{problem} (got {fmt(v)})")
        else:
            problem = f.check(value)
            if problem:
                shown = fmt(value) if f.type in ("float", "int") else _show(value)
                raise ConfigError(where, f"{problem} (got {shown})")
    return value


#: Fields renamed (section -> old name -> new name): a config with an old name is refused naming
#: the new one, never silently ignored. Bicchi & Melchiorri's method was called "seed" before.
RENAMED_FIELDS = {
    "solver": {
        "seed_tolerance": "bicchi_tolerance",
        "seed_max_iterations": "bicchi_max_iterations",
        "seed_max_step": "bicchi_max_step",
    }
}


def check_table(where: str, section: Section, table: Any, ranges: bool = True) -> dict:
    """One TOML table checked against `section` (ConfigError naming `where`), defaults filled in
    (ranges=False: types only, see validate)."""
    if not isinstance(table, dict):
        raise ConfigError(where, f"expected a table, got {_show(table)}")
    for key in table:
        if key not in section.fields_by_name:
            new = RENAMED_FIELDS.get(section.name, {}).get(key)
            if new is not None:
                raise ConfigError(f"{where}.{key}", f"renamed to {where}.{new} (after the method's authors)")
            raise ConfigError(f"{where}.{key}", "unknown field")
    out = {}
    for f in section.fields:
        name = f"{where}.{f.name}"
        if f.name not in table:
            if f.default is None:
                raise ConfigError(name, "missing field")
            out[f.name] = f.default
            continue
        out[f.name] = _check_value(name, f, table[f.name], ranges)
    return out


def validate(data: Mapping[str, Any], path: Path | None = None, *, ranges: bool = True, design: bool = True) -> Config:
    """Validate parsed TOML `data` against the schema of its `kind`; return a `Config`.

    ranges=False checks structure and types only, leaving out every range and rule between
    fields: for tests of the mathematics in limits the CLI does not accept (a carriage of
    infinite mass, a rigid beam). Every command validates with the ranges. design=False: the
    arm of a [truth] (its loop is the design's, so the rules of the firmware's observer, which
    is designed on the design's arm, are left out)."""
    where = str(path) if path is not None else "config"
    if not isinstance(data, Mapping):
        raise ConfigError(where, f"expected a table of sections, got {_show(data)}")
    kind = data.get("kind")
    kinds = ", ".join(sorted(SCHEMAS))
    if kind is None:
        raise ConfigError("kind", f"missing field (one of {kinds})")
    if not isinstance(kind, str):
        raise ConfigError("kind", f"expected a string (one of {kinds}), got {_show(kind)}")
    if kind not in SCHEMAS:
        raise ConfigError("kind", f"unknown kind {_show(kind)} (one of {kinds})")
    schema = SCHEMAS[kind]
    known = {s.name: s for s in schema.sections}
    for key in data:
        if key in ("truth", "robust") and kind in TRUTH_KINDS:
            continue
        if key != "kind" and key not in known:
            raise ConfigError(str(key), "unknown section")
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
            if len(items) > s.max_items:
                raise ConfigError(s.name, f"expected at most {s.max_items} [[{s.name}]] tables, got {len(items)}")
            out[s.name] = [check_table(f"{s.name}[{i}]", s, t, ranges) for i, t in enumerate(items)]
        else:
            out[s.name] = check_table(s.name, s, data[s.name], ranges)
    structure, rules = CROSS_CHECKS[kind]
    structure(out)
    if ranges and design:
        rules(out)
    elif ranges:
        _rack_arm_rules(out, design=False)  # only rack_arm configs have truths
    if "truth" in data and kind in TRUTH_KINDS:
        overrides = check_truth(data["truth"], schema, ranges=ranges)
        _truth_arm(out, overrides, path, ranges)  # the truth arm must be a valid arm too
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


def check_truth(table: Any, schema: Schema | None = None, where: str = "truth", ranges: bool = True) -> dict:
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
        out[name] = _check_value(here, f, value, ranges)
    return dict(sorted(out.items()))


def _truth_arm(
    design: Mapping[str, Any], overrides: Mapping[str, Any], path: Path | None, ranges: bool = True
) -> Config:
    """The design's fields with `overrides` applied, validated as a config of its own."""
    d = json.loads(json.dumps({k: v for k, v in design.items() if k != "truth"}))
    for name, value in overrides.items():
        sec, _, fname = name.partition(".")
        d.setdefault(sec, {})[fname] = value
    try:
        return Config(validate(d, path, ranges=ranges, design=False).to_dict(), path, overrides)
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


#: Backlash: the drive's contact mode omega times the plant's sub-step at most this. Measured on
#: the lost motion of a reversal (tests/host/test_rig.py, 0.3 N friction): 1e-8 m off its closed
#: form at omega h = 0.24, 0.4 % of the dead band at 1.08, 1.2 % at 3.4.
BACKLASH_CONTACT_STEP = 1.0


def require_kind(cfg: Config, kinds: tuple[str, ...], command: str) -> None:
    """A command that takes only some kinds refuses the others, naming the `kind` field."""
    if cfg.kind not in kinds:
        raise ConfigError("kind", f"flexarm {command} takes a {' or '.join(kinds)} config, got {cfg.kind!r}")


# ---------------------------------------------------------------------------------------------
# Rules between fields. `structure` checks run always (the code relies on them), `rules` with
# the ranges. Each raises ConfigError naming the field to change.


def _grid(where: str, end_time: float, period: float, limit: int = MAX_SAMPLES) -> int:
    n = samples(end_time, period)
    if n > limit:
        raise ConfigError(
            where,
            f"{fmt(n)} samples up to the end time {fmt(end_time)} s, above the bound "
            f"{limit} (use a longer period or a shorter horizon)",
        )
    return int(n)


def _rack_arm_structure(c: dict):
    task = c["task"]
    if task["end_time"] <= task["move_start"] + task["move_duration"]:
        raise ConfigError(
            "task.end_time", f"must be after the end of the move ({fmt(task['move_start'] + task['move_duration'])} s)"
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
                need = omega * c["loop"]["sample_period"] / BACKLASH_CONTACT_STEP
                if not need <= MAX_SUBSTEPS:  # also inf (a carriage or motor of almost no mass)
                    raise ConfigError(
                        "drive.backlash",
                        f"the drive's contact mode ({fmt(omega / (2 * math.pi))} Hz) would need more than "
                        f"{MAX_SUBSTEPS} plant sub-steps per control step (omega h <= {BACKLASH_CONTACT_STEP}): "
                        "leave the backlash out or soften the drive (drive.compliance)",
                    )
                need = math.ceil(need)
                raise ConfigError(
                    "plant.substeps",
                    f"with drive.backlash the drive's mode ({omega / (2 * math.pi):.0f} Hz) needs at least {need} "
                    f"sub-steps per control step (omega h <= {BACKLASH_CONTACT_STEP})",
                )
    rig = c.get("rig")
    if rig is not None and rig["jitter"] >= c["loop"]["sample_period"]:
        raise ConfigError("rig.jitter", f"must be less than loop.sample_period ({c['loop']['sample_period']} s)")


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


# Bare-beam mode estimates for the rules (nondimensional beta_k, omega_k = beta_k^2 / T0):
# every rack-system mode lies between the clamped-free beam's and the guided-free one's, and the
# rules need only bounds: beta_k >= (k - 1/2) pi (clamped-free: 1.875, 4.694, ...).
_BETA1_CLAMPED = 1.8751
MU_MAX = 1e3  # payload / beam mass
KALMAN_NOISE_MIN = 1e-6  # process noises at least this times the drive's stall force
ZETA1_MAX = 10.0  # Kelvin-Voigt damping ratio of the first bare mode


def no_move_rms_fraction(task: Mapping) -> float:
    """RMS over [0, end_time] of the bang-bang tip path divided by the stroke: the RMS tip error
    (as a fraction of the stroke) of a run in which the arm does not move at all.

    Per unit stroke the path is 2 tau^2 (tau < 1/2), 1 - 2 (1 - tau)^2 (tau < 1), 1 after, with
    tau = (t - move_start) / move_duration: its square integrates to (1/40 + 43/120) = 0.38333 of
    the move's duration, then 1 per second."""
    T, t0, end = task["move_duration"], task["move_start"], task["end_time"]
    return math.sqrt((23.0 / 60.0 * T + max(end - t0 - T, 0.0)) / end)


def _rack_arm_rules(c: dict, design: bool = True):
    task, b, inv, loop = c["task"], c["beam"], c["inverse"], c["loop"]
    end = task["end_time"]
    n_inv = _grid("inverse.sample_period", end, inv["sample_period"])
    n_loop = _grid("loop.sample_period", end, loop["sample_period"])
    steps = n_loop - 1

    # the beam and the payload
    l = b["length"]
    if b["thickness"] > l / 10:
        raise ConfigError(
            "beam.thickness",
            f"must be at most length / 10 = {fmt(l / 10)} m: Euler-Bernoulli "
            f"theory needs a slender beam (got {fmt(b['thickness'])})",
        )
    EI = b["youngs_modulus"] * b["width"] * b["thickness"] ** 3 / 12.0
    rhoA = b["density"] * b["width"] * b["thickness"]
    T0 = math.sqrt(rhoA * l**4 / EI)
    if c["payload"]["mass"] > MU_MAX * rhoA * l:
        raise ConfigError(
            "payload.mass",
            f"must be at most {fmt(MU_MAX)} times the beam's mass {fmt(rhoA * l)} kg (got {fmt(c['payload']['mass'])})",
        )
    if c["payload"]["inertia"] > MU_MAX * rhoA * l**3:
        raise ConfigError(
            "payload.inertia",
            f"must be at most {fmt(MU_MAX)} rho A l^3 = {fmt(MU_MAX * rhoA * l**3)} "
            f"kg m^2 (got {fmt(c['payload']['inertia'])})",
        )
    w1 = _BETA1_CLAMPED**2 / T0
    if b["kelvin_voigt"] * w1 / 2 > ZETA1_MAX:
        raise ConfigError(
            "beam.kelvin_voigt",
            f"damps the first bare mode ({fmt(w1 / (2 * math.pi))} Hz) with a "
            f"ratio {fmt(b['kelvin_voigt'] * w1 / 2)}, above {fmt(ZETA1_MAX)}",
        )

    # the band limit of the inverse
    fc = inv["bandwidth"]
    wc = 2 * math.pi * fc
    if fc > 0.5 / inv["sample_period"]:
        raise ConfigError(
            "inverse.bandwidth",
            f"must be at most the Nyquist frequency {fmt(0.5 / inv['sample_period'])} Hz "
            f"of inverse.sample_period (got {fmt(fc)})",
        )
    in_band = max(0, math.floor(math.sqrt(wc * T0) / math.pi + 0.5))  # (k - 1/2) pi below sqrt(wc T0)
    if in_band > loop["plant_modes"]:
        raise ConfigError(
            "inverse.bandwidth",
            f"holds about {in_band} bare-beam modes below {fmt(fc)} Hz, more than "
            f"loop.plant_modes = {loop['plant_modes']} that the plants model",
        )
    if inv["contour"] == "line":
        work = n_inv * LINE_NODES_PER_HZ_S * fc * max(end, 1.0)
        if work > MAX_LINE_WORK:
            raise ConfigError(
                "inverse.sample_period",
                f"the line contour would sum about {fmt(work)} node-times ({n_inv} samples), above "
                f"the bound {fmt(float(MAX_LINE_WORK))} (a longer period, a shorter "
                "horizon, a lower bandwidth or contour = fft)",
            )
    if inv["contour"] == "hosono":  # auto is the fft line now, which bounds its own nodes
        m = min(HOSONO_EULER_TERMS, inv["terms"] // 2)
        need = math.ceil(4.5 * wc * end / math.pi / 100.0) * 100
        if max(need, inv["terms"]) - m > HOSONO_TERMS_MAX:
            raise ConfigError(
                "inverse.bandwidth",
                f"needs {need} Hosono terms at t = {fmt(end)} s to cover "
                f"{fmt(fc)} Hz, above {HOSONO_TERMS_MAX + m} (lower the bandwidth, "
                "shorten the horizon or use contour = fft)",
            )
        t = np.arange(1, n_inv) * inv["sample_period"]
        nodes = float(np.maximum(np.ceil(4.5 * wc * t / math.pi / 100.0) * 100, inv["terms"]).sum())
        if nodes > MAX_HOSONO_NODES:
            raise ConfigError(
                "inverse.sample_period",
                f"the inverse needs {fmt(nodes)} Hosono nodes "
                f"({n_inv} samples), above the bound {MAX_HOSONO_NODES} "
                "(a longer period, a shorter horizon or a lower bandwidth)",
            )

    # the task against the sensors (DBC ranges) and linear statics
    r1, cpr = c["carriage"]["pinion_radius"], c["sensors"]["encoder_cpr"]
    per_count = 2 * math.pi * r1 / cpr
    travel = _dbc_range("SENSORS", "encoder_counts") * per_count
    stroke = task["stroke"]
    if abs(stroke) > travel:
        raise ConfigError(
            "task.stroke",
            f"must be within the carriage travel the encoder counts, +/- {fmt(travel)} m "
            f"(the DBC's encoder_counts x 2 pi r_1 / encoder_cpr; got {fmt(stroke)})",
        )
    f_range = _dbc_range("SENSORS", "tip_force")
    F, M = task["force_amplitude"], task["moment_amplitude"]
    if abs(F) > f_range:
        raise ConfigError(
            "task.force_amplitude",
            f"must be within the wrist sensor's range +/- {fmt(f_range)} N (the DBC's tip_force; got {fmt(F)})",
        )
    m_range = _dbc_range("SENSORS", "tip_moment")
    if abs(M) > m_range:
        raise ConfigError(
            "task.moment_amplitude",
            f"must be within the wrist sensor's range +/- {fmt(m_range)} N m (the DBC's tip_moment; got {fmt(M)})",
        )
    bend = abs(F) * l**3 / (3 * EI) + abs(M) * l**2 / (2 * EI)
    if bend > SMALL_DEFLECTION * l:
        name = (
            "task.force_amplitude" if abs(F) * l**3 / (3 * EI) >= abs(M) * l**2 / (2 * EI) else "task.moment_amplitude"
        )
        raise ConfigError(
            name,
            f"bends the beam statically by {fmt(bend)} m, more than {fmt(SMALL_DEFLECTION)} of its "
            f"length (linear theory)",
        )
    if "drive" in c and c["drive"]["compliance"] * abs(F) > SMALL_DEFLECTION * l:
        raise ConfigError(
            "drive.compliance",
            f"lets the carriage yield {fmt(c['drive']['compliance'] * abs(F))} m under "
            f"the tip force, more than {fmt(SMALL_DEFLECTION)} of the beam length",
        )

    # the loop's constants
    m = c["motor"]
    stall = m["torque_constant"] * m["supply_voltage"] / (m["resistance"] * c["carriage"]["pinion_radius"])
    if design:  # the IDENT run is the firmware's, on the design's tables
        _ident_rules(c)
    for key in ("kalman_force_noise", "kalman_modal_noise") if design else ():
        # the observer is the firmware's, designed on the design's drive: not a truth arm's rule
        if not KALMAN_NOISE_MIN * stall <= loop[key] <= stall:
            raise ConfigError(
                f"loop.{key}",
                f"must be between {fmt(KALMAN_NOISE_MIN)} and 1 times the drive's stall "
                f"force K_tau supply / (R r_1) = {fmt(stall)} N (got {fmt(loop[key])}): "
                "beyond, the observer's Riccati equation is ill-conditioned",
            )
    rig = c.get("rig")
    if rig is not None and rig["coulomb_friction"] * rig["static_friction_ratio"] > stall:
        raise ConfigError(
            "rig.coulomb_friction",
            f"the breakaway friction coulomb_friction x static_friction_ratio = "
            f"{fmt(rig['coulomb_friction'] * rig['static_friction_ratio'])} N is above the drive's stall force "
            f"K_tau supply / (R r_1) = {fmt(stall)} N: the carriage could never move",
        )
    dt = loop["sample_period"]
    res_v = _dbc_resolution("COMMAND", "armature_voltage")
    if loop["slew_rate"] * dt < res_v:
        raise ConfigError(
            "loop.slew_rate",
            f"allows {fmt(loop['slew_rate'] * dt)} V per step, less than one step of "
            f"the COMMAND frame ({fmt(res_v)} V): the command could never change",
        )
    if loop["y_err_max"] < 10 * per_count:
        raise ConfigError(
            "loop.y_err_max",
            f"must be at least 10 encoder counts ({fmt(10 * per_count)} m): the "
            "estimate's quantisation alone would fault",
        )
    if loop["pd_natural_frequency"] * dt > 0.5:
        raise ConfigError(
            "loop.pd_natural_frequency", f"times loop.sample_period must be at most 0.5: at most {fmt(0.5 / dt)} rad/s"
        )
    if steps * c["plant"]["substeps"] > MAX_PLANT_SUBSTEPS:
        raise ConfigError(
            "plant.substeps",
            f"{steps} control steps x {c['plant']['substeps']} sub-steps, above the bound {MAX_PLANT_SUBSTEPS}",
        )
    gauge = _dbc_range("SENSORS", "root_strain_raw") * loop["strain_per_count"]
    if c["sensors"]["strain_noise"] > gauge:
        raise ConfigError(
            "sensors.strain_noise",
            f"must be at most the gauge's range {fmt(gauge)} (the DBC's root_strain_raw x loop.strain_per_count)",
        )


def task_rules(c: Mapping) -> None:
    """The rules between the task's move and the rest of the system that depend on the move's
    duration: the commands that run the task as configured (check, invert, tables, simulate,
    sil) apply them; `invert --fastest` searches durations within the drive's limits without
    them (its candidates are validated as configs)."""
    task, loop, inv = c["task"], c["loop"], c["inverse"]
    T, stroke = task["move_duration"], abs(task["stroke"])
    std = math.sqrt(2.0) / (2 * math.pi * inv["bandwidth"])
    if std > T / 10:
        raise ConfigError(
            "inverse.bandwidth",
            f"smooths the move with a std of {fmt(std)} s, more than a tenth of task.move_duration: at least "
            f"{fmt(10 * math.sqrt(2) / (2 * math.pi * T))} Hz",
        )
    a_peak = 4 * stroke / T**2
    f_range = _dbc_range("SENSORS", "tip_force")
    if abs(task["force_amplitude"]) + c["payload"]["mass"] * a_peak > f_range:
        raise ConfigError(
            "task.force_amplitude",
            f"|F| plus the payload's peak inertial force {fmt(c['payload']['mass'] * a_peak)} N must be within "
            f"the wrist sensor's range {fmt(f_range)} N (the DBC's tip_force; got {fmt(task['force_amplitude'])})",
        )
    if loop["position_max"] <= stroke:
        raise ConfigError(
            "loop.position_max",
            f"must be above |task.stroke| = {fmt(stroke)} m: the carriage travels it in every nominal run",
        )
    v_peak = 2 * stroke / T
    if loop["velocity_max"] <= v_peak:
        raise ConfigError("loop.velocity_max", f"must be above the move's peak speed {fmt(v_peak)} m/s")


def sil_rules(c: Mapping, s: Mapping) -> None:
    """The [sil] bounds that depend on the task: `flexarm sil` (on the section's defaults too
    when it is left out) and `flexarm check` apply them; the other commands do not run the
    scenarios, and a config changed for them (a task that holds the tip still) stays usable.
    The bounds that do not depend on the task are the fields' ranges."""
    task, loop = c["task"], c["loop"]
    dt = loop["sample_period"]
    steps = int(samples(task["end_time"], dt)) - 1
    if task["stroke"] == 0:
        raise ConfigError(
            "task.stroke",
            "the SIL checks judge the tip error as a fraction of the stroke: [sil] needs a nonzero stroke",
        )
    r0 = no_move_rms_fraction(task)
    if s["tip_rms_bound"] > r0 / 2:
        raise ConfigError(
            "sil.tip_rms_bound",
            f"must be at most {fmt(r0 / 2)}: a run in which the arm does not move "
            f"has an RMS tip error of {fmt(r0)} of the stroke, and must fail",
        )
    if s["tip_rms_bound"] * s["drop_error_factor"] > r0 / 2:
        raise ConfigError(
            "sil.drop_error_factor",
            f"times tip_rms_bound must be at most {fmt(r0 / 2)} (half the RMS tip error of a run that does not move)",
        )
    k = sensor_timeout_steps()
    p = s["drop_fraction"]
    if p * steps < SCENARIO_EVENTS_MIN:
        raise ConfigError(
            "sil.drop_fraction",
            f"drops {fmt(p * steps)} SENSORS frames over the task in expectation, "
            f"fewer than {SCENARIO_EVENTS_MIN}: at least {fmt(SCENARIO_EVENTS_MIN / steps)}",
        )
    if steps * p**k > DROP_TIMEOUT_CHANCE:
        raise ConfigError(
            "sil.drop_fraction",
            f"at most {fmt((DROP_TIMEOUT_CHANCE / steps) ** (1 / k))}: above, {k} "
            f"drops in a row (the firmware's sensor timeout) come by chance, and "
            "the scenario no longer tests riding through drops",
        )
    if s["garbage_per_step"] * steps < SCENARIO_EVENTS_MIN:
        raise ConfigError(
            "sil.garbage_per_step",
            f"injects {fmt(s['garbage_per_step'] * steps)} frames over the task in "
            f"expectation, fewer than {SCENARIO_EVENTS_MIN}",
        )
    if s["stop_time"] >= task["end_time"]:
        raise ConfigError("sil.stop_time", f"must be before task.end_time = {fmt(task['end_time'])} s")
    need = (k + 1) * dt
    if s["stop_fault_time"] < need:
        raise ConfigError(
            "sil.stop_fault_time", f"must be at least the firmware's sensor timeout, {k} + 1 steps = {fmt(need)} s"
        )
    if s["stop_time"] + s["stop_fault_time"] > task["end_time"]:
        raise ConfigError(
            "sil.stop_fault_time",
            f"the stop at {fmt(s['stop_time'])} s plus this must lie within the task (end {fmt(task['end_time'])} s)",
        )


def _spring_link_structure(c: dict):
    task, link = c["task"], c["link"]
    if task["end_time"] <= task["start"] + task["duration"]:
        raise ConfigError(
            "task.end_time", f"must be after the end of the move ({fmt(task['start'] + task['duration'])} s)"
        )
    if c["loop"]["sample_period"] >= task["end_time"]:
        raise ConfigError("loop.sample_period", "must be shorter than task.end_time")
    for i in ("1", "2"):
        if link["lc" + i] > link["l" + i]:
            raise ConfigError("link.lc" + i, f"must lie on the part (<= l{i} = {fmt(link['l' + i])})")


def spring_link_frequency(link: Mapping, joint: Mapping) -> float:
    """Upper bound (rad/s) of the spring mode's frequency: K (1/J1 + 1/J2) with part 2 about the
    spring and part 1 (carrying part 2's mass at its end) about the hub."""
    J2 = link["I2"] + link["m2"] * link["lc2"] ** 2
    J1 = link["I1"] + link["m1"] * link["lc1"] ** 2 + link["m2"] * link["l1"] ** 2
    if J1 <= 0 or J2 <= 0:
        return math.inf
    return math.sqrt(joint["spring_stiffness"] * (1.0 / J1 + 1.0 / J2))


def _spring_link_rules(c: dict):
    task, loop = c["task"], c["loop"]
    dt = loop["sample_period"]
    _grid("loop.sample_period", task["end_time"], dt)
    if task["duration"] < 10 * dt:
        raise ConfigError("task.duration", f"must be at least 10 integration steps ({fmt(10 * dt)} s)")
    travel = abs(task["accel"]) * task["duration"] ** 2 / 4
    if travel > 2 * math.pi:
        raise ConfigError("task.accel", f"moves the output by {fmt(travel)} rad, more than one turn")
    if loop["pd_natural_frequency"] * dt > 0.5:
        raise ConfigError(
            "loop.pd_natural_frequency", f"times loop.sample_period must be at most 0.5: at most {fmt(0.5 / dt)} rad/s"
        )
    w = spring_link_frequency(c["link"], c["joint"])
    if w * dt > 0.5:
        raise ConfigError(
            "joint.spring_stiffness",
            f"gives a spring mode near {fmt(w)} rad/s: times loop.sample_period it must be at most 0.5 (the RK2 step)",
        )


def _dh_arm_structure(c: dict):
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
            raise ConfigError(f"waypoint[{i}].time", f"must be after the previous waypoint ({fmt(last)} s)")
        last = wp["time"]


def _dh_arm_rules(c: dict):
    joints = c["joint"]
    revolute = [j["type"] == "revolute" for j in joints]
    for i, (j, rev) in enumerate(zip(joints, revolute)):
        if rev and abs(j["setpoint"]) > ANGLE_MAX:
            raise ConfigError(
                f"joint[{i}].setpoint",
                f"a revolute set-point must be within two turns, +/- {fmt(ANGLE_MAX)} rad (got {fmt(j['setpoint'])})",
            )
    for k, wp in enumerate(c.get("waypoint", ())):
        for i, (q, rev) in enumerate(zip(wp["setpoint"], revolute)):
            if rev and abs(q) > ANGLE_MAX:
                raise ConfigError(
                    f"waypoint[{k}].setpoint[{i}]",
                    f"a revolute set-point must be within two turns, +/- {fmt(ANGLE_MAX)} rad (got {fmt(q)})",
                )
    if "schedule" in c:
        tau = c["sil"]["servo_time_constant"] if "sil" in c else SERVO_TIME_CONSTANT_DEFAULT
        period = c["schedule"]["sample_period"]
        if tau < period / SERVO_PERIODS_MAX:
            raise ConfigError(
                "sil.servo_time_constant",
                f"must be at least schedule.sample_period / {SERVO_PERIODS_MAX} = {fmt(period / SERVO_PERIODS_MAX)} s "
                f"(got {fmt(tau)}): the servo lag's factor exp(-T / tau) must stay above zero",
            )
        wps = c["waypoint"]
        n = _grid(
            "schedule.sample_period",
            wps[-1]["time"] - wps[0]["time"],
            c["schedule"]["sample_period"],
            MAX_SCHEDULE_SAMPLES,
        )
        work = n * c["solver"]["max_iterations"]
        if work > MAX_SCHEDULE_WORK:
            raise ConfigError(
                "schedule.sample_period",
                f"{n} samples x solver.max_iterations = {work} Gauss-Newton "
                f"steps, above the bound {MAX_SCHEDULE_WORK} (a longer period or "
                "fewer iterations)",
            )
    # Linear statics: under the largest end-effector wrench, at the largest lever arm the chain
    # can have (all its lengths and offsets in a line), every link and joint deflects little.
    wrenches = [c["load"]["wrench"]] + [wp["wrench"] for wp in c.get("waypoint", ())]
    f = max(math.hypot(*w[:3]) for w in wrenches)
    m = max(math.hypot(*w[3:]) for w in wrenches)
    reach = sum(j["a"] + abs(j["d"]) + (abs(j["setpoint"]) if not rev else 0.0) for j, rev in zip(joints, revolute))
    moment = m + f * reach
    for i, (j, rev) in enumerate(zip(joints, revolute)):
        a = j["a"]
        if a > 0:
            for key in ("bending_stiffness_y", "bending_stiffness_z"):
                bend = moment * a**2 / (2 * j[key]) + f * a**3 / (3 * j[key])
                if bend > SMALL_DEFLECTION * a:
                    raise ConfigError(
                        f"joint[{i}].{key}",
                        f"the link bends by up to {fmt(bend)} m under the load "
                        f"({fmt(f)} N, {fmt(m)} N m at up to {fmt(reach)} m), more "
                        f"than {fmt(SMALL_DEFLECTION)} of a = {fmt(a)} m (linear statics)",
                    )
            twist = moment * a / j["torsional_stiffness"]
            if twist > SMALL_DEFLECTION:
                raise ConfigError(
                    f"joint[{i}].torsional_stiffness",
                    f"the link twists by up to {fmt(twist)} rad under the load, more than {fmt(SMALL_DEFLECTION)} rad",
                )
        turn = j["compliance"] * (moment if rev else f)
        limit = SMALL_DEFLECTION * (1.0 if rev else max(reach, 1.0))
        if turn > limit:
            raise ConfigError(
                f"joint[{i}].compliance",
                f"the joint yields {fmt(turn)} {'rad' if rev else 'm'} under the "
                f"load, more than {fmt(limit)} (linear statics)",
            )


CROSS_CHECKS: dict[str, tuple[Callable[[dict], None], Callable[[dict], None]]] = {
    "rack_arm": (_rack_arm_structure, _rack_arm_rules),
    "spring_link": (_spring_link_structure, _spring_link_rules),
    "dh_arm": (_dh_arm_structure, _dh_arm_rules),
}


#: A config is a few kilobytes; reading stops here (a device or a huge file is not a config).
MAX_CONFIG_BYTES = 2**20


def load(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    path = Path(path)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block, a device never end
            raise ConfigError(str(path), "cannot read: not a regular file")
        with open(path, "rb") as fh:
            text = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read: {exc.strerror or exc}") from None
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(str(path), f"cannot read: larger than {MAX_CONFIG_BYTES} bytes, not a config")
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(str(path), f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(str(path), "not valid TOML: nested too deeply") from None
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
                constraint = constraint_doc(f.check)
                if f.default is not None:
                    constraint = (constraint + f"; default {f.default!r}").lstrip("; ")
                if f.why:
                    constraint = f"{constraint} ({f.why})" if constraint else f.why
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
                    constraint = constraint_doc(f.check)
                    if f.default is not None and not (isinstance(f.default, float) and math.isnan(f.default)):
                        constraint = (constraint + f"; default {f.default!r}").lstrip("; ")
                    elif f.default is not None:
                        constraint = (constraint + "; optional").lstrip("; ")
                    lines.append(f"| `{f.name}` | {f.type} | {f.unit or ''} | {constraint} | {f.doc} |")
                lines.append("")
        if schema.rules:
            lines += [f"Rules between the fields of `{schema.kind}` (each refusal names the field to change):", ""]
            lines += [f"- {r}" for r in schema.rules]
            lines.append("")
    return "\n".join(lines)
