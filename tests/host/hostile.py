"""Test helper (not a test module; the tests get it from the `hostile` fixture of conftest.py):
hypothesis strategies that generate configs over the schema of flexarm.config, hostile and
careless ones, a TOML writer for whatever they generate, and the helpers that run a command
in-process and judge what it printed and wrote.

FLEXARM_PROPERTY_SCALE=k multiplies every example count (k = 10 for a deep run);
FLEXARM_PROPERTY_RANDOM=1 draws new examples instead of the fixed (derandomized) ones;
FLEXARM_PROPERTY_NO_SHRINK=1 reports the first failing example as found (no shrinking: quicker
when each example runs a whole command).

`hostile_config(kinds)`: a committed config of one of `kinds`, with one to four mutations:
any field set to a value from its range (log-uniform, its ends), just outside it, an extreme
double (5e-324, 1e308, inf, nan, -0.0 ...), a huge integer, a value of the wrong type; a field
or section deleted, an unknown one added, a section replaced by a scalar or a list, `kind`
changed (to another kind, a list, a number). About half of them pass validation, so that the
checks after it (kind, rules between fields, grid bounds) are reached as well.

`valid_config(kind)`: a cheap config of the kind (short horizon, coarse grids) with physical
fields drawn over their whole ranges and the work-setting fields (horizon, sample periods,
series terms, band limit, mode and element counts) over cheap sub-ranges: what the full runs
use. Every value is inside its field's range; rules between fields may still refuse it.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import io
import json
import math
import os
import re
import tomllib
import warnings
from pathlib import Path

from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from flexarm import cli, config
from flexarm.paths import CONFIGS

SCALE = float(os.environ.get("FLEXARM_PROPERTY_SCALE", "1"))
RANDOM = bool(os.environ.get("FLEXARM_PROPERTY_RANDOM"))
NO_SHRINK = bool(os.environ.get("FLEXARM_PROPERTY_NO_SHRINK"))  # report the first failing example as found

BASES = {
    "rack_arm": ["default.toml", "sasaki_fig5_base_motion.toml", "sasaki_fig7_hold_tip.toml"],
    "spring_link": ["deluca_uniform.toml", "deluca_lambda0_1p5.toml"],
    "dh_arm": ["bicchi_3dof.toml", "bicchi_5dof.toml"],
}
_BASE_DATA = {k: [tomllib.loads((CONFIGS / f).read_text()) for f in files] for k, files in BASES.items()}
# The rig's sections (no committed config has them): the default arm with a compliant drive with
# backlash, every effect of [rig] on but friction, and a [truth] that is not the design. (With
# friction `flexarm sil` builds the plant in its checks, about a second each: the mutations and
# the generated truths switch it on in some examples.)
_RIG = copy.deepcopy(_BASE_DATA["rack_arm"][0])
_RIG["drive"] = {"compliance": 2e-6, "damping": 5.0, "backlash": 1e-4}
_RIG["rig"] = {
    "coulomb_friction": 0.0,
    "static_friction_ratio": 1.4,
    "current_limited": True,
    "encoder_scale_error": 0.01,
    "strain_gain_error": -0.02,
    "strain_offset": 2e-6,
    "force_offset": 0.02,
    "moment_offset": -1e-3,
    "latency_steps": 1,
    "jitter": 1e-4,
}
_RIG["plant"]["substeps"] = 4  # the backlash needs 4 at 1 ms
_RIG["truth"] = {"payload.mass": 0.06, "motor.torque_constant": 0.046}
_BASE_DATA["rack_arm"].append(_RIG)

HUGE = 1.7976931348623157e308
HOSTILE_FLOATS = [
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    1e-300,
    1e-30,
    1e-12,
    1e-6,
    1.0,
    -1.0,
    1e6,
    1e9,
    1e12,
    1e30,
    1e300,
    HUGE,
    -HUGE,
    -1e300,
    math.inf,
    -math.inf,
    math.nan,
]
HOSTILE_INTS = [0, 1, -1, 2, 3, 2**31, 2**62, 2**63 - 1, -(2**63), 10**12]
WRONG_TYPES = ["x", "", True, False, [], [1.0], {"a": 1}, [[1.0]], {"kind": "rack_arm"}]


# ---------------------------------------------------------------------------------------------
# TOML writer for anything the strategies make (inline tables for nested dicts, nan and inf).


def _string(text: str) -> str:
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04X}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _key(k: str) -> str:
    return k if k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k) else _string(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dump(data: dict, verify: bool = False) -> str:
    """TOML text of a parsed-config-like dict (scalars first, then tables, then arrays of
    tables); verify=True parses it back and compares (the tests of the writer do)."""
    lines = [
        f"{_key(k)} = {_value(v)}"
        for k, v in data.items()
        if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))
    ]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{_key(k)}]"] + [f"{_key(a)} = {_value(b)}" for a, b in v.items()]
    for k, v in data.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for t in v:
                lines += ["", f"[[{_key(k)}]]"] + [f"{_key(a)} = {_value(b)}" for a, b in t.items()]
    text = "\n".join(lines) + "\n"
    if verify:
        assert _same(tomllib.loads(text), data), "the TOML writer lost something"
    return text


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


# ---------------------------------------------------------------------------------------------
# Values.


def _bounds(f: config.Field):
    b = getattr(f.check, "bounds", None)
    return b() if b is not None else (None, None, False, False)


def _log_uniform(lo: float, hi: float):
    """Magnitudes spread over the decades between lo > 0 and hi."""
    return st.floats(math.log(lo), math.log(hi)).map(lambda x: min(max(math.exp(x), lo), hi))


@functools.cache
def in_range(f: config.Field):
    """Values inside the field's range: its ends, log-uniform magnitudes, uniform values."""
    lo, hi, lo_open, hi_open = _bounds(f)
    if f.type == "int":
        lo = -(2**63) if lo is None else int(lo) + (1 if lo_open else 0)
        hi = 2**63 - 1 if hi is None else int(hi)
        return st.one_of(st.sampled_from([lo, hi]), st.integers(lo, min(hi, lo + 10)), st.integers(lo, hi))
    lo = -1e9 if lo is None else float(lo)
    hi = 1e9 if hi is None else float(hi)
    parts = [st.floats(lo, hi, exclude_min=lo_open, exclude_max=hi_open)]
    ends = [x for x, open_ in ((lo, lo_open), (hi, hi_open)) if not open_]
    if ends:
        parts.append(st.sampled_from(ends))
    pos_lo = lo if lo > 0 else (hi * 1e-12 if hi > 0 else None)
    if pos_lo is not None and hi > pos_lo:
        parts.append(_log_uniform(pos_lo, hi))
        if lo <= 0 and not (lo == 0 and lo_open):
            parts.append(st.just(0.0))
    if lo < 0 and hi > 0:
        parts.append(_log_uniform(max(-lo * 1e-12, 1e-300), -lo).map(lambda x: -x))
    return st.one_of(parts)


@functools.cache
def out_of_range(f: config.Field):
    """Values just outside the field's range (where it has ends)."""
    lo, hi, _, _ = _bounds(f)
    outs = []
    if f.type == "int":
        outs = [int(lo) - 1] if lo is not None else []
        outs += [int(hi) + 1] if hi is not None and int(hi) + 1 < 2**63 else []
    elif f.type in ("float", "floats"):
        if lo is not None:
            outs += [math.nextafter(float(lo), -math.inf), float(lo) - abs(float(lo)) - 1.0]
        if hi is not None:
            outs += [math.nextafter(float(hi), math.inf), float(hi) * 10 + 1.0]
    return st.sampled_from(outs) if outs else st.nothing()


@functools.cache
def any_value(f: config.Field):
    """What a careless or hostile user may write for this field."""
    wrong = st.sampled_from(WRONG_TYPES)
    if f.type == "float":
        return st.one_of(
            in_range(f),
            in_range(f),
            out_of_range(f),
            st.sampled_from(HOSTILE_FLOATS),
            st.floats(),
            st.sampled_from(HOSTILE_INTS),
            wrong,
        )
    if f.type == "int":
        return st.one_of(
            in_range(f),
            in_range(f),
            out_of_range(f),
            st.sampled_from(HOSTILE_INTS),
            st.sampled_from(HOSTILE_FLOATS),
            wrong,
        )
    if f.type == "floats":
        one = st.one_of(in_range(f), in_range(f), st.sampled_from(HOSTILE_FLOATS), st.sampled_from(HOSTILE_INTS))
        return st.one_of(
            st.lists(one, min_size=6, max_size=6),
            st.lists(one, min_size=0, max_size=8),
            st.lists(st.sampled_from(WRONG_TYPES), min_size=1, max_size=3),
            wrong,
        )
    if f.type == "str":
        choices = _choices(f)
        return st.one_of(
            st.sampled_from(choices) if choices else st.text(max_size=8),
            st.text(max_size=12),
            st.sampled_from(HOSTILE_INTS),
            wrong,
        )
    if f.type == "bool":
        return st.one_of(st.booleans(), st.booleans(), st.sampled_from([0, 1, "true", 1.0]), wrong)
    raise AssertionError(f.type)


def _choices(f: config.Field) -> list[str]:
    doc = config.constraint_doc(f.check)
    return [c.strip() for c in doc[len("one of ") :].split(",")] if doc.startswith("one of ") else []


# ---------------------------------------------------------------------------------------------
# Configs.


def _tables_of(data: dict, section: config.Section) -> list[dict]:
    """The tables (one, or each of a repeated section) of `section` present in data."""
    v = data.get(section.name)
    if isinstance(v, dict):
        return [v]
    if isinstance(v, list):
        return [t for t in v if isinstance(t, dict)]
    return []


@st.composite
def _mutation(draw, data: dict, schema: config.Schema):
    sections = list(schema.sections)
    sec = draw(st.sampled_from(sections))
    what = draw(
        st.sampled_from(
            ["value"] * 12
            + ["delete_field", "unknown_field", "delete_section", "section_scalar", "unknown_section", "kind"]
            + ["truth", "robust"]
        )
    )
    if what == "truth":  # a [truth] table (rack_arm takes one; other kinds must refuse it)
        data["truth"] = draw(hostile_truth())
        return
    if what == "robust":  # a [robust] table (rack_arm takes one; other kinds must refuse it)
        data["robust"] = draw(hostile_robust())
        return
    if what == "kind":
        data["kind"] = draw(
            st.sampled_from(
                ["rack_arm", "spring_link", "dh_arm", "submarine", "", ["rack_arm"], 1, 2.5, True, {"x": 1}]
            )
        )
        return
    if what == "unknown_section":
        data[draw(st.sampled_from(["extra", "Beam", "loop2"]))] = {"x": 1.0}
        return
    if what == "delete_section":
        data.pop(sec.name, None)
        return
    if what == "section_scalar":
        data[sec.name] = draw(st.sampled_from([1.0, "beam", [], [1, 2], [{}], {}]))
        return
    tables = _tables_of(data, sec)
    if not tables:
        data[sec.name] = [{}] if sec.repeated else {}
        tables = _tables_of(data, sec)
    table = draw(st.sampled_from(tables))
    f = draw(st.sampled_from(list(sec.fields)))
    if what == "delete_field":
        table.pop(f.name, None)
    elif what == "unknown_field":
        table[draw(st.sampled_from(["lenght", "x", "Mass", "sample_rate"]))] = 1.0
    else:
        table[f.name] = draw(any_value(f))


TRUTH_FIELDS = [(s.name, f) for s in config.RACK_ARM.sections if s.name in config.TRUTH_SECTIONS for f in s.fields]


@st.composite
def hostile_truth(draw):
    """A [truth] table: physical fields with in-range or hostile values, and names that are no
    such field (unknown, not physical, malformed), as a dotted key or a nested table; or no
    table at all."""
    shape = draw(st.sampled_from(["table"] * 8 + ["scalar", "list", "empty"]))
    if shape == "scalar":
        return draw(st.sampled_from([1.0, "payload.mass", True]))
    if shape == "list":
        return [{"payload.mass": 0.1}]
    out: dict = {}
    if shape == "empty":
        return out
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(["in_range"] * 8 + ["field"] * 3 + ["nested", "unknown", "not_physical", "malformed"])
        )
        sec, f = draw(st.sampled_from(TRUTH_FIELDS))
        if kind == "in_range":  # most truths are plausible arms: the checks after the values are reached
            out[f"{sec}.{f.name}"] = draw(in_range(f)) if f.type in ("float", "int") else draw(any_value(f))
        elif kind == "field":
            out[f"{sec}.{f.name}"] = draw(any_value(f))
        elif kind == "nested":
            if not isinstance(out.get(sec), dict):
                out[sec] = {}
            out[sec][f.name] = draw(in_range(f)) if f.type in ("float", "int") else draw(any_value(f))
        elif kind == "unknown":
            out[draw(st.sampled_from(["payload.masss", "payloads.mass", "rig.x"]))] = 1.0
        elif kind == "not_physical":
            out[draw(st.sampled_from(["task.stroke", "loop.lambda", "plant.substeps", "sil.mode"]))] = 0.2
        else:
            out[draw(st.sampled_from(["payload", "a.b.c", ""]))] = 0.1
    return out


_ROBUST = _BASE_DATA["rack_arm"][0]["robust"]


@st.composite
def hostile_robust(draw):
    """A [robust] table: the default config's with one to three changes (a setting or a
    distribution field set to any value, a distribution added for a physical field with any
    bounds, for an unknown, non-physical or bool field, or deleted, an unknown setting), or
    what is no table (a scalar, [robust.vary] a scalar or a list)."""
    shape = draw(st.sampled_from(["table"] * 8 + ["scalar", "vary_scalar", "vary_empty"]))
    if shape == "scalar":
        return draw(st.sampled_from([1.0, "robust", [], True]))
    out = copy.deepcopy(_ROBUST)
    if shape == "vary_scalar":
        out["vary"] = draw(st.sampled_from([1.0, "payload.mass", [{"dist": "uniform"}]]))
        return out
    if shape == "vary_empty":
        out["vary"] = {}
        return out
    for _ in range(draw(st.integers(1, 3))):
        what = draw(st.sampled_from(["setting"] * 3 + ["dist"] * 4 + ["add"] * 2 + ["name", "delete", "unknown"]))
        vary = out["vary"]
        if what == "setting":
            f = draw(st.sampled_from(list(config.ROBUST_SETTINGS.fields)))
            out[f.name] = draw(any_value(f))
        elif what == "dist" and vary:
            name = draw(st.sampled_from(sorted(vary)))
            f = draw(st.sampled_from(list(config.ROBUST_DIST.fields)))
            vary[name][f.name] = draw(any_value(f))
        elif what == "add":
            sec, f = draw(st.sampled_from(TRUTH_FIELDS))
            lo, hi = draw(any_value(f)), draw(any_value(f))  # also a bool field's values: refused
            dist = {"dist": draw(st.sampled_from(["uniform", "normal", "loguniform", "gamma"])), "lo": lo, "hi": hi}
            if draw(st.booleans()):
                dist["relative"] = draw(st.booleans())
            if dist["dist"] == "normal" and draw(st.booleans()):
                dist["sd"] = draw(st.sampled_from([-1.0, 0.0, 1e-9, 0.1, math.nan, math.inf]))
            vary[f"{sec}.{f.name}"] = dist
        elif what == "name":
            bad = draw(st.sampled_from(["payload.masss", "task.stroke", "loop.lambda", "rig.current_limited", "a.b.c", ""]))
            vary[bad] = {"dist": "uniform", "lo": 0.9, "hi": 1.1, "relative": True}
        elif what == "delete" and vary:
            vary.pop(draw(st.sampled_from(sorted(vary))))
        else:
            out[draw(st.sampled_from(["sample", "Seed", "workers"]))] = 1
    return out


@st.composite
def hostile_truth_file(draw):
    """The text of a `--truth FILE`: one [truth] table as above, or what a careless user writes
    instead (other tables beside it, none, not TOML)."""
    shape = draw(st.sampled_from(["truth"] * 8 + ["other", "none", "garbage"]))
    if shape == "garbage":
        return draw(st.sampled_from(["[truth\n", "truth = \n", "\x00\xff"]))
    if shape == "none":
        return dump({"payload": {"mass": 0.1}})
    data = {"truth": draw(hostile_truth())}
    if shape == "other":
        data["beam"] = {"length": 0.5}
    return dump(data)


def base_config(kinds=tuple(config.SCHEMAS)):
    """A committed config (or the rig's base) unchanged: for the runs whose hostile part is
    elsewhere (a --truth file)."""
    return st.sampled_from([d for k in kinds for d in _BASE_DATA[k]]).map(copy.deepcopy)


@st.composite
def hostile_config(draw, kinds=tuple(config.SCHEMAS)):
    kind = draw(st.sampled_from(list(kinds)))
    data = copy.deepcopy(draw(st.sampled_from(_BASE_DATA[kind])))
    schema = config.SCHEMAS[kind]
    for _ in range(draw(st.integers(1, 4))):
        draw(_mutation(data, schema))
    return data


# Work-setting fields and the cheap sub-ranges the full runs draw them from (the bounds of the
# whole ranges are the prepare-level properties' business).
CHEAP = {
    "rack_arm": {
        "task": {
            "end_time": (0.25, 0.6),
            "move_start": (0.02, 0.08),
            "move_duration": (0.1, 0.15),
            "force_onset": (0.0, 0.2),
            "moment_onset": (0.0, 0.2),
            "force_rise": (1e-6, 0.2),
            "moment_rise": (1e-6, 0.2),
        },
        "inverse": {"sample_period": (5e-3, 1e-2), "terms": (40, 200), "bandwidth": (25.0, 50.0)},
        "loop": {"sample_period": (5e-3, 1e-2), "plant_modes": (2, 12), "modes": (1, 4)},
        "plant": {"elements": (20, 24), "substeps": (1, 4)},
        "ident": {
            "period": (0.5, 1.5),
            "periods": (2, 4),
            "settle_periods": (0, 1),
            "lines": (2, 12),
            "f_min": (0.5, 4.0),
            "f_max": (2.0, 25.0),
            "ramp_pause": (0.0, 1.0),
            "ramp_rate": (0.5, 5.0),
            "ramp_peak": (0.0, 0.5),
        },
    },
    "spring_link": {
        "task": {"end_time": (0.3, 0.6), "start": (0.0, 0.05), "duration": (0.1, 0.25)},
        "loop": {"sample_period": (1e-3, 5e-3)},
    },
    "dh_arm": {"schedule": {"sample_period": (0.05, 0.5)}},
}

_CHEAP_BASE = {
    "rack_arm": lambda d: (
        d.pop("sil", None),
        d["task"].update(
            end_time=0.4,
            move_start=0.05,
            move_duration=0.12,
            force_onset=0.05,
            moment_onset=0.05,
            force_rise=0.1,
            moment_rise=0.1,
        ),
        # contour auto (the fft line) as committed; the mutations switch it to fft, hosono or line
        d["inverse"].update(sample_period=1e-2, terms=100, bandwidth=40.0),
        d["loop"].update(sample_period=1e-2),
        # a short IDENT run (370 steps): f_max below a quarter of the coarse loop's rate, five lines
        d.setdefault("ident", {}).update(
            period=1.0, periods=3, settle_periods=1, lines=5, f_min=1.0, f_max=20.0,
            ramp_peak=0.3, ramp_rate=1.0, ramp_pause=0.5,
        ),
        # the rig's base keeps its drive: its backlash needs about 31 sub-steps at 10 ms
        d["plant"].update(elements=20, substeps=32 if d.get("drive", {}).get("backlash", 0.0) > 0 else 1),
    ),
    "spring_link": lambda d: d["task"].update(end_time=0.4, start=0.0, duration=0.2),
    "dh_arm": lambda d: None,
}


def _cheap(f: config.Field, lo, hi):
    if f.type == "int":
        return st.integers(int(lo), int(hi))
    return st.one_of(st.sampled_from([float(lo), float(hi)]), st.floats(float(lo), float(hi)))


@st.composite
def valid_config(draw, kind: str, mutations: tuple[int, int] = (1, 6)):
    """A cheap config of `kind` with in-range values (see the module doc)."""
    data = copy.deepcopy(draw(st.sampled_from(_BASE_DATA[kind])))
    _CHEAP_BASE[kind](data)
    schema = config.SCHEMAS[kind]
    cheap = CHEAP[kind]
    numeric = [
        (s, f)
        for s in schema.sections
        for f in s.fields
        if f.type in ("float", "int", "bool", "str") and s.name in data
    ]
    for _ in range(draw(st.integers(*mutations))):
        s, f = draw(st.sampled_from(numeric))
        tables = _tables_of(data, s)
        if not tables:
            continue
        table = draw(st.sampled_from(tables))
        if f.name in cheap.get(s.name, {}):
            table[f.name] = draw(_cheap(f, *cheap[s.name][f.name]))
        elif f.type in ("float", "int"):
            table[f.name] = draw(in_range(f))
        elif f.type == "bool":
            table[f.name] = draw(st.booleans())
        else:
            choices = _choices(f)
            if choices:
                table[f.name] = draw(st.sampled_from(choices))
    return data


# `flexarm sil`'s cheap variant (valid_sil_config): the [sil] rules need about 100 steps at
# least (drop_fraction <= 0.1 must drop >= 10 SENSORS frames in expectation, and 5 drops in a row
# must stay rare), so the horizon and the loop period get sub-ranges of their own, and a [sil]
# section that passes its rules over all of them (N = 133 to 300 steps).
_CHEAP_SIL_WORK = {"task": {"end_time": (0.8, 1.2)}, "loop": {"sample_period": (4e-3, 6e-3)}}
_CHEAP_SIL = {
    "mode": "both",
    "timing": "lockstep",
    "command_timeout": 0.5,
    "tip_rms_bound": 0.05,  # the cheap grids track worse than the design (2.6e-3 m RMS of 0.1 m in both)
    "unstable_lambda": 0.55,
    "divergence_steps_max": 2000,
    "fault_zero_steps": 3,
    "drop_fraction": 0.08,  # >= 10 / 133 drops, 300 x 0.08^5 < 0.01 runs of 5
    "drop_error_factor": 2.0,
    "stop_time": 0.5,
    "stop_fault_time": 0.1,  # >= (5 + 1) x 6 ms, and 0.5 + 0.1 within 0.8 s
    "garbage_per_step": 0.5,
    "realtime_miss_fraction": 0.0,
    "vm_cpus": 1,
    "vm_memory": 1024,
    "vm_clock": "icount",
}
SIL_SECTION = next(s for s in config.RACK_ARM.sections if s.name == "sil")


@st.composite
def valid_sil_config(draw, mutations: tuple[int, int] = (1, 6), sil_mutations: tuple[int, int] = (0, 2)):
    """A cheap rack_arm config for `flexarm sil` (valid_config's, with _CHEAP_SIL_WORK's horizon
    and loop period, the inverse's period equal to the loop's, and the [sil] section _CHEAP_SIL)
    with `sil_mutations` of its [sil] fields,
    each inside its range (the rules between them and the task may still refuse it)."""
    data = draw(valid_config("rack_arm", mutations))
    for sec, fields in _CHEAP_SIL_WORK.items():
        for name, (lo, hi) in fields.items():
            f = next(f for s in config.RACK_ARM.sections if s.name == sec for f in s.fields if f.name == name)
            data[sec][name] = draw(_cheap(f, lo, hi))
    # `flexarm sil` refuses tables on two periods (the firmware streams them on the loop's)
    data["inverse"]["sample_period"] = data["loop"]["sample_period"]
    data["sil"] = dict(_CHEAP_SIL)
    for _ in range(draw(st.integers(*sil_mutations))):
        f = draw(st.sampled_from(list(SIL_SECTION.fields)))
        if f.type in ("float", "int"):
            data["sil"][f.name] = draw(in_range(f))
        else:
            data["sil"][f.name] = draw(st.sampled_from(_choices(f)))
    return data


@st.composite
def valid_robust(draw):
    """A cheap [robust] table for full runs: one to three of the default config's distributions
    (relative bounds redrawn between 0.5 and 1.5 of the design, a uniform one made normal), few
    search points (corners of at most 2^3, a Latin hypercube of at most 4, at most one round of
    refinement)."""
    names = draw(st.lists(st.sampled_from(sorted(_ROBUST["vary"])), min_size=1, max_size=3, unique=True))
    vary = {n: copy.deepcopy(_ROBUST["vary"][n]) for n in names}
    for d in vary.values():
        if d.get("relative") and draw(st.booleans()):
            d["lo"], d["hi"] = sorted([draw(st.floats(0.5, 1.5)), draw(st.floats(0.5, 1.5))])
        if d["dist"] == "uniform" and d.get("relative") and draw(st.booleans()):
            d.update(dist="normal", sd=draw(st.floats(0.01, 0.5)))
    return {
        "samples": 4,
        "seed": draw(st.integers(0, 2**63 - 1)),
        "corners": draw(st.booleans()),
        "lhs": draw(st.integers(0, 4)),
        "refine": draw(st.integers(0, 1)),
        "refine_rounds": draw(st.integers(0, 1)),
        "vary": vary,
    }


@st.composite
def valid_truth_file(draw):
    """The text of a `--truth FILE` of one to three physical fields, each inside its range (the
    arm they make may still break a rule between fields)."""
    out = {}
    for _ in range(draw(st.integers(1, 3))):
        sec, f = draw(st.sampled_from(TRUTH_FIELDS))
        if f.type in ("float", "int"):
            out[f"{sec}.{f.name}"] = draw(in_range(f))
        elif f.type == "bool":
            out[f"{sec}.{f.name}"] = draw(st.booleans())
    return dump({"truth": out})


def changes(data: dict) -> dict:
    """What a generated config changed against the committed config of its kind it came from
    (the closest one), 'section.field' -> value: for the verbose output of the tests."""
    kind = data.get("kind")
    best = None
    for base in _BASE_DATA.get(kind, []) if isinstance(kind, str) else []:
        diff = {}
        for sec, body in data.items():
            tables = body if isinstance(body, list) else [body]
            ref = base.get(sec)
            refs = ref if isinstance(ref, list) else [ref]
            for i, t in enumerate(tables):
                if not isinstance(t, dict):
                    diff[sec] = t
                    continue
                r = refs[i] if i < len(refs) and isinstance(refs[i], dict) else {}
                for k, v in t.items():
                    if k not in r or not _same(r[k], v):
                        diff[f"{sec}{f'[{i}]' if isinstance(body, list) else ''}.{k}"] = v
        if best is None or len(diff) < len(best):
            best = diff
    return best if best is not None else {"kind": kind}


# ---------------------------------------------------------------------------------------------
# Running commands and judging their output.


def examples(n: int) -> settings:
    return settings(
        max_examples=max(1, int(n * SCALE)),
        deadline=None,
        derandomize=not RANDOM,
        database=None,
        suppress_health_check=list(HealthCheck),
        phases=[Phase.explicit, Phase.reuse, Phase.generate] if NO_SHRINK else list(Phase),
    )


# Commands and their arguments (CONFIG is replaced by the file, OUT by an output folder).
# TRUTH by a generated --truth file (hostile_truth_file); LOG by an IDENT log next to the config
# (ident.log: the checks before the work only need it to be a file); OUT.toml by OUT + ".toml".
COMMANDS = {
    "check": ["check", "CONFIG"],
    "invert": ["invert", "CONFIG", "--out", "OUT"],
    "invert --fastest": ["invert", "CONFIG", "--fastest", "--out", "OUT"],
    "tables": ["tables", "CONFIG", "--out", "OUT"],
    "lambda": ["lambda", "CONFIG", "--json", "--plot", "--out", "OUT"],
    "simulate": ["simulate", "CONFIG", "--out", "OUT"],
    "simulate --truth": ["simulate", "CONFIG", "--plant", "fe", "--truth", "TRUTH", "--out", "OUT"],
    "correct": ["correct", "CONFIG", "--json"],
    "sil": ["sil", "CONFIG", "--out", "OUT"],
    "sil --truth": ["sil", "CONFIG", "--truth", "TRUTH", "--out", "OUT"],
    "identify": ["identify", "LOG", "--config", "CONFIG", "--out", "OUT.toml"],
    "robust": ["robust", "CONFIG", "--samples", "4", "--workers", "1", "--out", "OUT"],
}
# the kinds each command takes (test_cli_kinds has the same table)
KINDS = {
    "check": tuple(config.SCHEMAS),
    "invert": ("rack_arm",),
    "invert --fastest": ("rack_arm",),
    "tables": ("rack_arm", "dh_arm"),
    "lambda": ("rack_arm", "spring_link"),
    "simulate": ("rack_arm", "spring_link"),
    "simulate --truth": ("rack_arm",),
    "correct": ("rack_arm", "dh_arm"),
    "sil": ("rack_arm", "dh_arm"),
    "sil --truth": ("rack_arm",),
    "identify": ("rack_arm",),
    "robust": ("rack_arm",),
}

_NAME = r"[A-Za-z_][\w-]*(\[\d+\])?"
# a field, a [truth] entry (truth.SECTION.FIELD), a [robust.vary] one (robust.vary.SECTION.FIELD),
# or the file
WHERE = re.compile(rf"^(kind|{_NAME}(\.[^\s.:]+(\[\d+\])?)?|(truth|robust\.vary)\.[^\s:]*|.*/.*|.+\.toml)$")
NONFINITE = re.compile(r"(?<![A-Za-z_])[-+]?(nan|inf|infinity)f?(?![A-Za-z_])", re.I)


def argv_for(command: str, cfg_path: Path, out: Path, extra=(), truth: Path | None = None) -> list[str]:
    log = Path(cfg_path).parent / "ident.log"
    if "LOG" in COMMANDS[command] and not log.exists():
        log.write_text("")
    names = {"CONFIG": str(cfg_path), "OUT": str(out), "TRUTH": str(truth), "LOG": str(log), "OUT.toml": f"{out}.toml"}
    return [names.get(a, a) for a in COMMANDS[command]] + list(extra)


def run_in_process(argv, prepare_only=False):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rc = cli.main(argv, prepare_only=prepare_only)
    return rc, out.getvalue(), err.getvalue(), w


def assume_valid(data: dict) -> None:
    """Discard (hypothesis.assume) a generated config that does not pass validation: the full
    runs' claim is about the ones that do."""
    from hypothesis import assume

    try:
        config.validate(data)
    except config.ConfigError:
        assume(False)


def assert_no_numeric_warnings(caught) -> None:
    """No overflow or invalid-value RuntimeWarning among the warnings a run recorded."""
    bad = [
        str(w.message)
        for w in caught
        if issubclass(w.category, RuntimeWarning) and ("overflow" in str(w.message) or "invalid value" in str(w.message))
    ]
    assert not bad, bad


def assert_one_line_naming_a_field(rc: int, err: str, allowed=(2,)):
    """Exit 2 (or another allowed code) with exactly one `flexarm:` line, the last one, naming a
    field of the config (config errors) or an option; never a traceback."""
    assert "Traceback" not in err and "internal error" not in err, err
    assert rc in allowed, (rc, err)
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("flexarm:")]
    assert len(lines) == 1 and err.strip().splitlines()[-1] == lines[0], err
    line = lines[0]
    if rc == 3:  # a solver without a solution says so; no field is at fault
        return
    if line.startswith("flexarm: config error: "):
        where = line[len("flexarm: config error: ") :].split(": ", 1)[0]
        assert WHERE.match(where), line
    else:
        assert re.search(r"--[a-z-]+|kind|[a-z_]+\.[a-z_]+", line), line


def no_nonfinite_text(text: str, what: str):
    m = NONFINITE.search(text)
    assert m is None, f"{what}: non-finite value {m.group(0)!r} in {text[max(0, m.start() - 80) : m.end() + 80]!r}"


def strict_json(text: str):
    def bad(name):
        raise AssertionError(f"non-finite JSON constant {name}")

    return json.loads(text, parse_constant=bad)


def check_outputs(command: str, out: Path, stdout: str):
    """Every file a successful run wrote, and its stdout, hold finite numbers only."""
    no_nonfinite_text(stdout, f"{command} stdout")
    if command in ("lambda", "correct") and stdout.strip().startswith("{"):
        strict_json(stdout)
    if out.exists():
        for p in sorted(out.rglob("*")):
            if p.suffix == ".json":
                strict_json(p.read_text())
            elif p.suffix in (".csv", ".c", ".h"):
                no_nonfinite_text(p.read_text(), str(p.name))


# ---------------------------------------------------------------------------------------------
# The committed configs with changes, written out, refused.


def base(name="default.toml") -> dict:
    return tomllib.loads((CONFIGS / name).read_text())


def changed(name: str, **changes) -> dict:
    """A committed config with 'section__field' (or 'section__i__field') changes."""
    d = base(name)
    for key, value in changes.items():
        parts = key.split("__")
        table = d[parts[0]][int(parts[1])] if len(parts) == 3 else d.setdefault(parts[0], {})
        table[parts[-1]] = value
    return d


def write(tmp_path, data, name="c.toml") -> Path:
    p = tmp_path / name
    p.write_text(dump(data, verify=True))
    return p


def refused(tmp_path, data, command, where, *, process=False, extra=()):
    """`command` on data: exit 2, one line naming `where`, nothing written (process=True: in a
    real `flexarm` process)."""
    import subprocess
    import sys

    cfg, out = write(tmp_path, data), tmp_path / "out"
    argv = argv_for(command, cfg, out, extra)
    if process:
        flexarm = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")
        r = subprocess.run([*flexarm, *argv], capture_output=True, text=True, timeout=300)
        rc, err = r.returncode, r.stderr
    else:
        rc, _, err, _ = run_in_process(argv)
    assert_one_line_naming_a_field(rc, err)
    assert f"config error: {where}:" in err, err
    assert not out.exists()
    return err
