"""C code generation for the firmware tables (contract: firmware/core/fa_tables.h).

Every table becomes one `.c`/`.h` pair: a `const` data array and a `const fa_table_t` header
(magic, schema, format, id, shape, period, start, scale, units, CRC-32, config hash), both in
the linker section `.fa_tables`. The CRC-32 covers the header fields (serialised little-endian,
`header_bytes`) and then the stored data, so the firmware trusts no header field the CRC does
not vouch for. The MODEL table is always float32, the IDENT excitation always Q15. `check_set` refuses, before anything is written, a set the firmware's boot check
(firmware/core/tablecheck.c) would refuse: periods or starts that differ, out of bounds, a
MODEL discretised at another period, a supply above the COMMAND range, tables too large. `fa_tables_index.c` adds the directory `fa_tables[]`
(pointers indexed by id - 1) in the input section `.fa_tables.index`, which the Cortex-M4
linker scripts put first in the output section `.fa_tables`.

Values are written as the shortest decimal that rounds back to the same float32, so the C
compiler stores exactly the bytes whose CRC the header carries (a Unity test recomputes every
CRC with fa_crc32). Output is a pure function of the arrays and the config hash: no dates, no
paths, no dictionary-order effects.

Intel HEX of the section: `link_hex` links the generated tables with arm-none-eabi-gcc at a
given address (the `data` pointers are link-time addresses, so the bytes exist only after a
link) and extracts the section with objcopy; `parse_ihex` reads such a file back and checks
every record's checksum.
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import tempfile
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

__all__ = [
    "MAGIC",
    "SCHEMA",
    "FORMAT_F32",
    "FORMAT_Q15",
    "FORMATS",
    "UNITS_LEN",
    "Q15_ONE",
    "TABLE_IDS",
    "JOINT_TABLE_IDS",
    "JOINT_MAX",
    "JOINT_UNITS",
    "table_id",
    "table_set",
    "units_field",
    "MODEL_MAX_N",
    "MODEL_MAX_STATE",
    "MODEL_SENSORS",
    "MODEL_LOADS",
    "MODEL_FIELDS",
    "MODEL_FLOATS",
    "CodegenError",
    "Table",
    "Encoded",
    "pack_model",
    "unpack_model",
    "quantise_q15",
    "encode",
    "c_float",
    "table_header",
    "table_source",
    "index_header",
    "index_source",
    "manifest",
    "render",
    "parse_ihex",
    "ihex_image",
    "M4_ARCH",
    "link_hex",
]

# --- the contract (fa_tables.h) -------------------------------------------------------------

MAGIC = 0x42415446  # "FTAB" little-endian
SCHEMA = 2  # 2: the CRC covers the header; MODEL carries period_s
FORMAT_F32, FORMAT_Q15 = 0, 1
FORMATS = {"f32": FORMAT_F32, "q15": FORMAT_Q15}
UNITS_LEN = 16  # char units[16], NUL-padded (so at most 15 characters)
Q15_ONE = 32768

#: table name -> (id, C enum constant); the names are also the file stems and C symbols.
TABLE_IDS = {
    "u_ff": (1, "FA_TABLE_U_FF"),
    "w_b_ref": (2, "FA_TABLE_W_B_REF"),
    "y_ref": (3, "FA_TABLE_Y_REF"),
    "correction": (4, "FA_TABLE_CORRECTION"),
    "model": (5, "FA_TABLE_MODEL"),
    "ident": (6, "FA_TABLE_IDENT"),
}

#: The serial (Denavit-Hartenberg) arm's table set, from a dh_arm config: ids of their own, so a
#: firmware build can never mistake one set for the other (fa_tables.h, fa_joint_table_id_t).
JOINT_TABLE_IDS = {
    "joint_setpoint": (16, "FA_TABLE_JOINT_SETPOINT"),
    "joint_nominal": (17, "FA_TABLE_JOINT_NOMINAL"),
    "joint_limits": (18, "FA_TABLE_JOINT_LIMITS"),
}
JOINT_MAX = 8  # FA_JOINT_MAX: columns of a joint table (the JOINT_SETPOINT joint index is 0..7)
#: Joint tables carry one unit letter per column in the header's units[16] ("rad" -> 'r',
#: "m" -> 'm'), so that 8 joints fit: "rrmrrrrr".
JOINT_UNITS = {"rad": "r", "m": "m"}

# Bounds of the firmware's boot check (tablecheck.h, protocol.h; a test compares them).
PERIOD_MIN_S, PERIOD_MAX_S = 1e-5, 0.1  # FA_PERIOD_MIN_S, FA_PERIOD_MAX_S (as float32)
RUN_STEPS_MAX = 1 << 24  # FA_RUN_STEPS_MAX: t0 / period + rows <= this
TABLE_MAX_BYTES = 4 << 20  # FA_TABLE_MAX_BYTES of the host/Linux build
COMMAND_VOLTS_MAX = 32.767  # FA_COMMAND_VOLTS_MAX, the DBC's COMMAND range

MODEL_MAX_N = 5
MODEL_MAX_STATE = 2 * MODEL_MAX_N
MODEL_SENSORS = 2
MODEL_LOADS = 2

#: fa_model_t, in declaration order: (field, natural shape for n = MAX, padded length).
#: Matrices are row-major and sit in the top-left of their MAX-sized block.
MODEL_FIELDS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("n", ()),
    ("period_s", ()),
    ("A", (MODEL_MAX_STATE, MODEL_MAX_STATE)),
    ("B", (MODEL_MAX_STATE,)),
    ("E", (MODEL_MAX_STATE, MODEL_LOADS)),
    ("C", (MODEL_SENSORS, MODEL_MAX_STATE)),
    ("L", (MODEL_MAX_STATE, MODEL_SENSORS)),
    ("ay", (MODEL_MAX_STATE,)),
    ("by", ()),
    ("ew", (MODEL_LOADS,)),
    ("cy", (MODEL_MAX_N,)),
    ("Kp", ()),
    ("Kd", ()),
    ("R", ()),
    ("K_tau", ()),
    ("K_b", ()),
    ("r1", ()),
    ("supply_V", ()),
    ("slew_V_per_s", ()),
    ("y_err_max", ()),
    ("state_max", (MODEL_MAX_STATE,)),
    ("encoder_m_per_count", ()),
    ("strain_per_unit", ()),
    ("lambda", ()),
    ("lambda0", ()),
    ("ident_kp", ()),
    ("ident_kd", ()),
    ("ident_periods", ()),
    ("ident_ramp_peak_V", ()),
    ("ident_ramp_rate_V_per_s", ()),
    ("ident_pause_s", ()),
    ("ident_travel_max", ()),
)
MODEL_FLOATS = sum(int(np.prod(s)) for _, s in MODEL_FIELDS)


def table_id(name: str) -> tuple[int, str]:
    """(id, C enum constant) of a table of either set; KeyError for an unknown name."""
    return TABLE_IDS[name] if name in TABLE_IDS else JOINT_TABLE_IDS[name]


def table_set(names) -> dict[str, tuple[int, str]]:
    """The id map of the set the table names belong to (rack arm or joint set)."""
    names = set(names)
    return JOINT_TABLE_IDS if names and names <= set(JOINT_TABLE_IDS) else TABLE_IDS


def units_field(table) -> str:
    """The header's units string: comma-separated units, or for a joint table one letter per
    column (JOINT_UNITS)."""
    if table.name in JOINT_TABLE_IDS:
        bad = [u for u in table.units if u not in JOINT_UNITS]
        if bad:
            raise CodegenError(f"{table.name}: joint units are rad or m, got {bad[0]!r}")
        return "".join(JOINT_UNITS[u] for u in table.units)
    return ",".join(table.units)


class CodegenError(ValueError):
    """Arrays that cannot become a valid table (shape, NaN, units too long, ...)."""


class F32RangeError(CodegenError):
    """A table value float32 cannot carry (check_f32_range)."""


@dataclass(frozen=True)
class Table:
    """One table in SI units before encoding. `data` is (rows, cols); `source` names the
    producing function, or starts with "stand-in" when a placeholder stands for it."""

    name: str
    data: np.ndarray
    units: tuple[str, ...]
    period_s: float
    t0_s: float
    source: str
    doc: str
    notes: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Encoded:
    """A table as the firmware stores it: raw values, header fields and the quantisation error."""

    table: Table
    format: int
    scale: float  # as stored (float32)
    raw: np.ndarray  # flat float32 or int16, row-major
    crc32: int  # over header_bytes(self, config_hash) and raw
    max_error: np.ndarray  # per column, SI: worst |value - stored value|
    config_hash: str = "0" * 16  # the hash crc32 was taken with (hex, first 16 digits used)

    @property
    def rows(self) -> int:
        return int(self.table.data.shape[0])

    @property
    def cols(self) -> int:
        return int(self.table.data.shape[1])

    @property
    def id(self) -> int:
        return table_id(self.table.name)[0]


# --- MODEL table layout ---------------------------------------------------------------------


def pack_model(model: dict) -> np.ndarray:
    """Flatten a firmware-model dict (fa_model_t field names) into the fa_model_t float order.

    A matrix may come in its natural size (2n x 2n, 2n x 2, 2 x 2n, vectors of n or 2n): it is
    placed in the top-left of its MAX-sized block and the rest is zero. Unknown or missing
    fields are errors, so the host and the firmware cannot silently disagree on the layout."""
    names = [f for f, _ in MODEL_FIELDS]
    extra = sorted(set(model) - set(names))
    missing = [f for f in names if f not in model]
    if extra or missing:
        raise CodegenError(f"model fields: missing {missing}, unknown {extra}")
    n = float(np.asarray(model["n"]))
    if n != int(n) or not 1 <= n <= MODEL_MAX_N:
        raise CodegenError(f"model.n must be an integer in [1, {MODEL_MAX_N}], got {n}")
    parts = []
    for name, shape in MODEL_FIELDS:
        value = np.asarray(model[name], dtype=float)
        block = np.zeros(shape)
        if value.ndim != len(shape) or any(v > s for v, s in zip(value.shape, shape)):
            raise CodegenError(f"model.{name}: shape {value.shape} does not fit {shape}")
        block[tuple(slice(0, v) for v in value.shape)] = value
        parts.append(block.ravel())
    return np.concatenate(parts)


def unpack_model(flat: np.ndarray) -> dict:
    """Inverse of pack_model (padded blocks), for tests and the manifest."""
    out, k = {}, 0
    for name, shape in MODEL_FIELDS:
        size = int(np.prod(shape))
        out[name] = np.asarray(flat[k : k + size]).reshape(shape) if shape else float(flat[k])
        k += size
    return out


# --- encoding -------------------------------------------------------------------------------


def quantise_q15(values: np.ndarray) -> tuple[np.ndarray, float]:
    """int16 raw values and the float32 full scale with value = scale * raw / 32768.

    The scale is max|x| * 32768/32767, so the largest magnitude maps to +-32767 and both signs
    use the same range; raw values are rounded to nearest and clipped."""
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    scale = np.float32(peak * Q15_ONE / (Q15_ONE - 1)) if peak > 0 else np.float32(1.0)
    raw = np.clip(np.rint(values * Q15_ONE / float(scale)), -(Q15_ONE - 1), Q15_ONE - 1)
    return raw.astype("<i2"), float(scale)


def header_bytes(table: Table, fmt_code: int, scale: float, rows: int, cols: int, config_hash: str) -> bytes:
    """The header fields under the CRC (fa_tables.h): magic u32, schema u16, format u16, id,
    rows, cols u32, period, t0, scale float32, units[16] NUL-padded, config_hash[8]; 56 bytes."""
    units = units_field(table).encode()
    return (
        struct.pack(
            "<IHHIIIfff",
            MAGIC,
            SCHEMA,
            fmt_code,
            table_id(table.name)[0],
            rows,
            cols,
            np.float32(table.period_s),
            np.float32(table.t0_s),
            np.float32(scale),
        )
        + units.ljust(UNITS_LEN, b"\0")
        + bytes.fromhex(config_hash[:16])
    )


F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).tiny)  # smallest normal float32, 1.18e-38
F32_HALF_ULP = 2.0**-24  # float32's relative rounding


def _column_names(table: Table) -> list[tuple]:
    """(name, flat indices[, scale indices]) of each group of values judged together: each
    column of a time series, each fa_model_t field of the MODEL table (its values are unrelated
    quantities); a joint vector table's columns with the whole table as their scale."""
    rows, cols = np.shape(table.data)
    if table.name == "model" and rows == MODEL_FLOATS and cols == 1:
        out, k = [], 0
        for name, shape in MODEL_FIELDS:
            size = int(np.prod(shape))
            out.append((f"model.{name}", np.arange(k, k + size)))
            k += size
        return out
    units = table.units if len(table.units) == cols else table.units * cols
    groups = [(f"{table.name} column {c} ({units[c]})", np.arange(c, rows * cols, cols)) for c in range(cols)]
    if table.name in JOINT_VECTOR_TABLES:  # rows of joint vectors: their round-off scale is the table's
        everything = np.arange(rows * cols)
        return [(what, idx, everything) for what, idx in groups]
    return groups


# The joint tables whose rows are the joint vector of one solve (flexarm.statics): the
# round-off of each element is relative to the vector's largest element, whatever its joint's
# unit (a prismatic joint at 0 m beside revolute ones at ~1 rad comes out at ~1e-32 m); the
# check takes the table's largest element as that scale.
JOINT_VECTOR_TABLES = ("joint_setpoint", "joint_nominal")


def check_f32_range(name: str, data: np.ndarray, groups) -> None:
    """Refuse values that float32 cannot carry: beyond its range (overflow), and nonzero values
    below its normal range (underflow: they lose their precision or become 0) unless they are
    below float32's rounding of the largest value of their column or field anyway (the
    pre-actuation tail of a time series decays through the subnormals to 0 harmlessly), or of
    the group's scale indices where a group has them (JOINT_VECTOR_TABLES: the whole table)."""
    flat = np.asarray(data, dtype=float).ravel()
    for what, idx, *scale in groups:
        v = np.abs(flat[idx])
        if v.size == 0:
            continue
        over = v > F32_MAX
        if over.any():
            k = int(np.argmax(over))
            raise F32RangeError(
                f"{name}: {what}: {flat[idx][k]:.6g} (row {k}) is beyond the float32 range +/- {F32_MAX:.6g}"
            )
        peak = float(np.abs(flat[scale[0]]).max()) if scale else float(v.max())
        under = (v > 0) & (v < F32_TINY) & (v >= F32_HALF_ULP * peak)
        if under.any():
            k = int(np.argmax(under))
            raise F32RangeError(
                f"{name}: {what}: {flat[idx][k]:.6g} (row {k}) is below the normal float32 "
                f"range ({F32_TINY:.6g}) and not negligible beside its largest value {peak:.6g}"
            )


def _check_header_f32(table: Table) -> None:
    """The header's period and start are float32 too."""
    for what, v in (("period_s", table.period_s), ("t0_s", table.t0_s)):
        if not np.isfinite(v) or abs(v) > F32_MAX or 0 < abs(v) < F32_TINY:
            raise CodegenError(f"{table.name}: {what} = {v!r} is not a normal float32")


def encode(table: Table, fmt: str = "f32", config_hash: str = "0" * 16) -> Encoded:
    """Check a table against the contract and convert it to its stored form; the CRC is taken
    with `config_hash` (render() takes it again with the set's hash when they differ)."""
    data = np.asarray(table.data, dtype=float)
    if table.name not in TABLE_IDS and table.name not in JOINT_TABLE_IDS:
        raise CodegenError(f"unknown table {table.name!r}")
    if data.ndim != 2 or data.shape[0] < 1 or data.shape[1] < 1:
        raise CodegenError(f"{table.name}: data must be (rows, cols), got shape {data.shape}")
    if not np.all(np.isfinite(data)):
        bad = int(np.argmax(~np.isfinite(data).all(axis=1)))
        raise CodegenError(f"{table.name}: non-finite value in row {bad}")
    if table.name in JOINT_TABLE_IDS:
        if not 1 <= data.shape[1] <= JOINT_MAX:
            raise CodegenError(f"{table.name}: {data.shape[1]} joints, the firmware streams at most {JOINT_MAX}")
        if len(table.units) != data.shape[1]:
            raise CodegenError(f"{table.name}: {len(table.units)} units for {data.shape[1]} joints")
    units = units_field(table)
    if len(table.units) not in (1, data.shape[1]) or len(units.encode()) >= UNITS_LEN:
        raise CodegenError(
            f"{table.name}: units {units!r} do not fit {data.shape[1]} columns in {UNITS_LEN - 1} characters"
        )
    if table.name == "model" and fmt != "f32":
        fmt = "f32"  # the firmware reads the MODEL table as fa_model_t (floats)
    if table.name == "ident":
        fmt = "q15"  # the excitation: 2^-15 of its peak is finer than COMMAND's 1 mV
    _check_header_f32(table)
    if fmt == "f32":
        check_f32_range(table.name, data, _column_names(table))
        raw32 = data.astype("<f4")
        raw, scale, stored = raw32.ravel(), 1.0, raw32.astype(float)
    elif fmt == "q15":
        peak = float(np.max(np.abs(data)))
        if peak > F32_MAX * (Q15_ONE - 1) / Q15_ONE or 0 < peak < F32_TINY:
            raise CodegenError(
                f"{table.name}: full scale {peak:.6g} is not a normal float32 ({F32_TINY:.6g} to {F32_MAX:.6g})"
            )
        raw, scale = quantise_q15(data.ravel())
        stored = (np.float32(scale) * raw.astype(np.float32) / np.float32(Q15_ONE)).astype(float)
        stored = stored.reshape(data.shape)
    else:
        raise CodegenError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})")
    err = np.max(np.abs(data - stored), axis=0)
    head = header_bytes(table, FORMATS[fmt], scale, data.shape[0], data.shape[1], config_hash)
    crc = zlib.crc32(raw.tobytes(), zlib.crc32(head)) & 0xFFFFFFFF
    return Encoded(table, FORMATS[fmt], scale, raw, crc, err, config_hash)


def _with_hash(enc: Encoded, config_hash: str) -> Encoded:
    """The same table with its CRC taken over `config_hash`."""
    if enc.config_hash[:16] == config_hash[:16]:
        return enc
    head = header_bytes(enc.table, enc.format, enc.scale, enc.rows, enc.cols, config_hash)
    return replace(enc, crc32=zlib.crc32(enc.raw.tobytes(), zlib.crc32(head)) & 0xFFFFFFFF, config_hash=config_hash)


def _check_rack_set(encs: list[Encoded]) -> None:
    """Refuse a set that the firmware's boot check would refuse (CodegenError naming the table):
    one table per id, one sample period for all (within [PERIOD_MIN_S, PERIOD_MAX_S], compared
    as the float32 the firmware stores) and one start t0 >= 0 with t0 / period + rows <=
    RUN_STEPS_MAX, data within TABLE_MAX_BYTES, the MODEL discretised at that period and its
    supply within the COMMAND range."""
    by_name = {e.table.name: e for e in encs}
    missing = sorted(set(TABLE_IDS) - set(by_name))
    if missing or len(by_name) != len(encs):
        raise CodegenError(f"table set: need one table of each of {sorted(TABLE_IDS)}, missing {missing}")
    ref = by_name["y_ref"].table
    period = _check_grid(encs, ref)
    model = unpack_model(np.asarray(by_name["model"].raw, dtype=float))
    f32 = np.float32
    if f32(model["period_s"]) != period:
        raise CodegenError(f"model: discretised at {model['period_s']:g} s, the tables' period is {ref.period_s:g} s")
    if not model["supply_V"] <= f32(COMMAND_VOLTS_MAX):
        raise CodegenError(
            f"model: supply_V = {model['supply_V']:g} V above the COMMAND range (+/- {COMMAND_VOLTS_MAX} V)"
        )
    ident = by_name["ident"]
    peak, rate = f32(model["ident_ramp_peak_V"]), f32(model["ident_ramp_rate_V_per_s"])
    quarter = int(peak / (rate * period) + f32(0.5)) if peak > 0 else 0
    pause = int(f32(model["ident_pause_s"]) / period + f32(0.5))
    if model["ident_periods"] * ident.rows + pause + 4 * quarter > RUN_STEPS_MAX:
        raise CodegenError(f"ident: the IDENT schedule exceeds the firmware's {RUN_STEPS_MAX} steps")
    stored = ident.raw.astype(float) * (ident.scale / Q15_ONE if ident.format == FORMAT_Q15 else 1.0)
    if np.max(np.abs(stored)) > model["supply_V"]:
        raise CodegenError(f"ident: excitation beyond the supply ({model['supply_V']:g} V)")


def _check_grid(encs: list[Encoded], ref: Table) -> np.float32:
    """One sample period (within the firmware's bounds, as float32) and one start for all tables
    of a set, the run's steps and every table's bytes within the firmware's limits; returns the
    period as the firmware stores it."""
    f32 = np.float32
    period, t0 = f32(ref.period_s), f32(ref.t0_s)
    if not f32(PERIOD_MIN_S) <= period <= f32(PERIOD_MAX_S):
        raise CodegenError(
            f"{ref.name}: period {float(period):g} s outside the firmware's [{PERIOD_MIN_S:g}, {PERIOD_MAX_S:g}] s"
        )
    for e in sorted(encs, key=lambda e: e.id):
        t = e.table
        if f32(t.period_s) != period:
            raise CodegenError(
                f"{t.name}: period {t.period_s:g} s differs from {ref.name}'s {ref.period_s:g} s "
                "(the firmware streams every table on the loop period)"
            )
        if f32(t.t0_s) != t0:
            raise CodegenError(f"{t.name}: start t0 {t.t0_s:g} s differs from {ref.name}'s {ref.t0_s:g} s")
        if not (t0 >= 0 and float(t0) / float(period) + e.rows <= RUN_STEPS_MAX):
            raise CodegenError(
                f"{t.name}: t0 {t.t0_s:g} s and {e.rows} rows exceed the firmware's {RUN_STEPS_MAX} steps"
            )
        if e.raw.nbytes > TABLE_MAX_BYTES:
            raise CodegenError(f"{t.name}: {e.raw.nbytes} bytes, the firmware takes at most {TABLE_MAX_BYTES}")
    return period


def _stored(e: Encoded) -> np.ndarray:
    """The values as the firmware reads them (SI), rows x cols."""
    if e.format == FORMAT_F32:
        return np.asarray(e.raw, dtype=np.float32).astype(float).reshape(e.rows, e.cols)
    return (np.float32(e.scale) * e.raw.astype(np.float32) / np.float32(Q15_ONE)).astype(float).reshape(e.rows, e.cols)


def _check_joint_set(encs: list[Encoded]) -> None:
    """Refuse a joint set that the firmware's check (core/sarm_tables.c) would refuse: the three
    joint tables once each, one grid, the same joints (count and units) in all, one row of
    limits, every limit positive, set-point tables of the same length whose rows never step by more
    than the tracking bound (the drives could not follow such a jump without the divergence
    fault)."""
    by_name = {e.table.name: e for e in encs}
    missing = sorted(set(JOINT_TABLE_IDS) - set(by_name))
    if missing or len(by_name) != len(encs):
        raise CodegenError(f"joint table set: need one table of each of {sorted(JOINT_TABLE_IDS)}, missing {missing}")
    sp, nom, lim = by_name["joint_setpoint"], by_name["joint_nominal"], by_name["joint_limits"]
    _check_grid(encs, sp.table)
    for e in (nom, lim):
        if e.cols != sp.cols or tuple(e.table.units) != tuple(sp.table.units):
            raise CodegenError(f"{e.table.name}: joints {e.table.units} differ from joint_setpoint's {sp.table.units}")
    if nom.rows != sp.rows:
        raise CodegenError(f"joint_nominal: {nom.rows} rows, joint_setpoint has {sp.rows}")
    if lim.rows != 1:
        raise CodegenError(f"joint_limits: {lim.rows} rows, the firmware reads one (the tracking bound)")
    bound = _stored(lim)[0]
    if not np.all(bound > 0):
        raise CodegenError("joint_limits: every tracking bound must be > 0")
    for e in (sp, nom):
        q = _stored(e)
        if q.shape[0] > 1:
            jump = np.abs(np.diff(q, axis=0))
            k, j = np.unravel_index(int(np.argmax(jump / bound)), jump.shape)
            if jump[k, j] > bound[j]:
                raise CodegenError(
                    f"{e.table.name}: joint {j + 1} steps by {jump[k, j]:.3g} {e.table.units[j]} after row {k}, "
                    f"more than its tracking bound {bound[j]:.3g} (schedule.tracking_error_max_{e.table.units[j]})"
                )


def check_set(encs: list[Encoded]) -> None:
    """Refuse a set (rack arm or joint set, by its names) that the firmware's boot check would
    refuse (CodegenError naming the table)."""
    if table_set(e.table.name for e in encs) is JOINT_TABLE_IDS:
        _check_joint_set(encs)
    else:
        _check_rack_set(encs)


# --- C text ---------------------------------------------------------------------------------


def c_float(x) -> str:
    """Shortest decimal literal that a correctly rounding C compiler maps to this float32."""
    s = np.format_float_scientific(np.float32(x), unique=True, trim="0", exp_digits=2)
    return s + "f"


def _c_values(enc: Encoded, indent: str = "    ") -> str:
    if enc.format == FORMAT_F32:
        items = [c_float(v) for v in enc.raw]
    else:
        items = [str(int(v)) for v in enc.raw]
    per_line = enc.cols if enc.cols > 1 else 8
    lines = [indent + ", ".join(items[i : i + per_line]) + "," for i in range(0, len(items), per_line)]
    return "\n".join(lines)


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _banner(what: str, config_hash: str) -> str:
    return (
        f"/* Generated by flexarm tables (host/flexarm/codegen.py); do not edit, run `make tables`.\n"
        f" * Config SHA-256 {config_hash}\n"
        f" * {what} */\n"
    )


def table_header(enc: Encoded, config_hash: str) -> str:
    """The `.h` of one table: the extern header struct and its shape as macros."""
    name, t = enc.table.name, enc.table
    guard = f"FLEXARM_TABLE_{name.upper()}_H"
    return (
        _banner(t.doc, config_hash) + f'#ifndef {guard}\n#define {guard}\n\n#include "fa_tables.h"\n\n'
        f"#define FA_TABLE_{name.upper()}_ROWS {enc.rows}u\n"
        f"#define FA_TABLE_{name.upper()}_COLS {enc.cols}u\n\n"
        f"extern const fa_table_t fa_table_{name};\n\n#endif\n"
    )


def table_source(enc: Encoded, config_hash: str) -> str:
    """The `.c` of one table: data array and header struct, both in section .fa_tables."""
    enc = _with_hash(enc, config_hash)
    name, t = enc.table.name, enc.table
    hash_bytes = bytes.fromhex(config_hash[:16])
    units = units_field(t)
    if name == "model":
        fields = unpack_model(np.asarray(enc.raw, dtype=float))
        body = []
        for fname, shape in MODEL_FIELDS:
            v = fields[fname]
            if shape:
                flat = np.asarray(v).ravel()
                per = shape[-1] if len(shape) == 2 else len(flat)
                rows = [", ".join(c_float(x) for x in flat[i : i + per]) for i in range(0, len(flat), per)]
                inner = ",\n        ".join(rows)
                body.append(f"    .{fname} = {{\n        {inner}}},")
            else:
                body.append(f"    .{fname} = {c_float(v)},")
        data_decl = "FA_TABLE_SECTION static const fa_model_t fa_table_model_data = {\n" + "\n".join(body) + "\n};\n"
        data_ref = "&fa_table_model_data"
        check = (
            f"typedef char fa_table_model_size_check[(sizeof(fa_model_t) == {enc.rows}u * sizeof(float)) ? 1 : -1];\n\n"
        )
    else:
        ctype = "float" if enc.format == FORMAT_F32 else "int16_t"
        data_decl = (
            f"FA_TABLE_SECTION static const {ctype} fa_table_{name}_data[{enc.rows}u * {enc.cols}u] = {{\n"
            + _c_values(enc)
            + "\n};\n"
        )
        data_ref = f"fa_table_{name}_data"
        check = ""
    return (
        _banner(t.doc, config_hash) + f'#include "fa_table_{name}.h"\n\n' + check + data_decl + "\n"
        f"FA_TABLE_SECTION const fa_table_t fa_table_{name} = {{\n"
        f"    .magic = FA_TABLE_MAGIC,\n"
        f"    .schema = FA_TABLE_SCHEMA,\n"
        f"    .format = {'FA_FORMAT_F32' if enc.format == FORMAT_F32 else 'FA_FORMAT_Q15'},\n"
        f"    .id = {table_id(name)[1]},\n"
        f"    .rows = FA_TABLE_{name.upper()}_ROWS,\n"
        f"    .cols = FA_TABLE_{name.upper()}_COLS,\n"
        f"    .period_s = {c_float(t.period_s)},\n"
        f"    .t0_s = {c_float(t.t0_s)},\n"
        f"    .scale = {c_float(enc.scale)},\n"
        f"    .units = {_c_string(units)},\n"
        f"    .crc32 = 0x{enc.crc32:08X}u,\n"
        f"    .config_hash = {{{', '.join(f'0x{b:02X}u' for b in hash_bytes)}}},\n"
        f"    .data = {data_ref},\n"
        f"}};\n"
    )


def _index_names(encs: list[Encoded]) -> tuple[str, str, int]:
    """(C array, count macro, first id) of the set's directory."""
    if table_set(e.table.name for e in encs) is JOINT_TABLE_IDS:
        return "fa_joint_tables", "FA_JOINT_TABLE_COUNT", min(i for i, _ in JOINT_TABLE_IDS.values())
    return "fa_tables", "FA_TABLE_COUNT", 1


def index_header(encs: list[Encoded], config_hash: str) -> str:
    names = sorted((e.id, e.table.name) for e in encs)
    incl = "".join(f'#include "fa_table_{n}.h"\n' for _, n in names)
    array, count, first = _index_names(encs)
    what = f"Directory of all tables, indexed by id - {first}."
    return (
        _banner(what, config_hash) + "#ifndef FLEXARM_TABLES_INDEX_H\n#define FLEXARM_TABLES_INDEX_H\n\n"
        '#include "fa_tables.h"\n' + incl + "\n"
        f"/* {array}[id - {first}] is the table with that id (first in section .fa_tables). */\n"
        f"extern const fa_table_t *const {array}[{count}];\n\n#endif\n"
    )


def index_source(encs: list[Encoded], config_hash: str) -> str:
    by_id = {e.id: e.table.name for e in encs}
    ids = table_set(by_id.values())
    missing = sorted(set(i for i, _ in ids.values()) - set(by_id))
    if missing:
        raise CodegenError(f"no table for id(s) {missing}")
    array, count, first = _index_names(encs)
    entries = "".join(f"    &fa_table_{by_id[i]},\n" for i in sorted(by_id))
    return (
        _banner(f"Directory of all tables, indexed by id - {first}.", config_hash) + '#include "fa_tables_index.h"\n\n'
        f"typedef char fa_tables_count_check[({count} == {len(by_id)}) ? 1 : -1];\n\n"
        "/* Its own input section, which the linker scripts place first in .fa_tables. */\n"
        "#if defined(__GNUC__)\n"
        '__attribute__((section(".fa_tables.index"), used))\n'
        "#endif\n"
        f"const fa_table_t *const {array}[{count}] = {{\n" + entries + "};\n"
    )


def manifest(encs: list[Encoded], config_hash: str, config_name: str, numeric_env: dict | None = None) -> dict:
    """Machine-readable summary: per table the header fields, source and quantisation error;
    `numeric_env` (flexarm.numenv.describe) says how the values were computed."""
    tables = []
    for e in sorted((_with_hash(e, config_hash) for e in encs), key=lambda e: e.id):
        t = e.table
        tables.append(
            {
                "name": t.name,
                "id": e.id,
                "files": [f"fa_table_{t.name}.c", f"fa_table_{t.name}.h"],
                "format": "f32" if e.format == FORMAT_F32 else "q15",
                "rows": e.rows,
                "cols": e.cols,
                "period_s": float(np.float32(t.period_s)),
                "t0_s": float(np.float32(t.t0_s)),
                "scale": e.scale,
                "units": list(t.units),
                "crc32": f"0x{e.crc32:08X}",
                "bytes": int(e.raw.nbytes),
                "max_abs": [float(x) for x in np.max(np.abs(t.data), axis=0)],
                "max_quantisation_error": [float(x) for x in e.max_error],
                "source": "stand-in" if t.source.startswith("stand-in") else t.source,
                "source_detail": t.source,
                "doc": t.doc,
                "notes": t.notes,
            }
        )
    out = {
        "schema": SCHEMA,
        "magic": f"0x{MAGIC:08X}",
        "config": config_name,
        "config_hash": config_hash,
        "section": ".fa_tables",
        "tables": tables,
    }
    if numeric_env is not None:
        out["numeric_environment"] = numeric_env
    return out


def render(encs: list[Encoded], config_hash: str, config_name: str, numeric_env: dict | None = None) -> dict[str, str]:
    """Every file of a tables directory, name -> text (CRCs taken with config_hash)."""
    encs = [_with_hash(e, config_hash) for e in encs]
    files = {}
    for e in encs:
        files[f"fa_table_{e.table.name}.h"] = table_header(e, config_hash)
        files[f"fa_table_{e.table.name}.c"] = table_source(e, config_hash)
    files["fa_tables_index.h"] = index_header(encs, config_hash)
    files["fa_tables_index.c"] = index_source(encs, config_hash)
    files["manifest.json"] = (
        json.dumps(manifest(encs, config_hash, config_name, numeric_env), indent=2, sort_keys=True) + "\n"
    )
    return files


# --- Intel HEX ------------------------------------------------------------------------------


def parse_ihex(text: str) -> dict[int, int]:
    """Bytes of an Intel HEX file as {address: byte}; raises ValueError on any bad record
    (syntax, length, checksum) or a missing end-of-file record."""
    mem: dict[int, int] = {}
    base, ended = 0, False
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if ended:
            raise ValueError(f"line {lineno}: data after the end-of-file record")
        if not line.startswith(":") or len(line) < 11 or len(line) % 2 == 0:
            raise ValueError(f"line {lineno}: not an Intel HEX record")
        rec = bytes.fromhex(line[1:])
        count, addr, kind, payload = rec[0], int.from_bytes(rec[1:3], "big"), rec[3], rec[4:-1]
        if len(payload) != count:
            raise ValueError(f"line {lineno}: byte count {count} but {len(payload)} data bytes")
        if sum(rec) & 0xFF:
            raise ValueError(f"line {lineno}: bad checksum")
        if kind == 0:
            for i, b in enumerate(payload):
                mem[base + addr + i] = b
        elif kind == 1:
            ended = True
        elif kind == 2:
            base = int.from_bytes(payload, "big") << 4
        elif kind == 4:
            base = int.from_bytes(payload, "big") << 16
        elif kind in (3, 5):
            pass  # start address records: no data
        else:
            raise ValueError(f"line {lineno}: unknown record type {kind}")
    if not ended:
        raise ValueError("no end-of-file record")
    return mem


def ihex_image(mem: dict[int, int]) -> tuple[int, bytes]:
    """(start address, contiguous bytes) of a parsed HEX; raises ValueError on gaps."""
    if not mem:
        raise ValueError("empty HEX file")
    lo, hi = min(mem), max(mem)
    if len(mem) != hi - lo + 1:
        raise ValueError("HEX data is not contiguous")
    return lo, bytes(mem[a] for a in range(lo, hi + 1))


M4_ARCH = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")


def link_hex(tables_dir: Path, include_dir: Path, address: int, out: Path, toolchain: str = "arm-none-eabi-") -> None:
    """Compile the tables in `tables_dir` for the Cortex-M4, link them with section .fa_tables
    at `address` (directory first, as in the firmware's linker script) and write that section
    alone as Intel HEX to `out`."""
    gcc, objcopy = toolchain + "gcc", toolchain + "objcopy"
    for tool in (gcc, objcopy):
        if shutil.which(tool) is None:
            raise CodegenError(f"{tool} not found (Debian package gcc-arm-none-eabi)")
    sources = sorted(Path(tables_dir).glob("fa_table*.c"))
    with tempfile.TemporaryDirectory(prefix="flexarm-hex-") as tmp_name:
        tmp = Path(tmp_name)
        objs = []
        for src in sources:
            obj = tmp / (src.stem + ".o")
            _run(
                [
                    gcc,
                    "-std=c99",
                    "-O2",
                    *M4_ARCH,
                    "-I",
                    str(include_dir),
                    "-I",
                    str(tables_dir),
                    "-c",
                    "-o",
                    str(obj),
                    str(src),
                ]
            )
            objs.append(str(obj))
        script = tmp / "tables.ld"
        script.write_text(
            "SECTIONS\n{\n"
            f"    .fa_tables 0x{address:08X} : ALIGN(4)\n"
            "    {\n        KEEP(*(.fa_tables.index))\n        KEEP(*(.fa_tables))\n"
            "    }\n    /DISCARD/ : { *(.comment) *(.note*) }\n}\n"
        )
        elf = tmp / "tables.elf"
        _run(
            [
                gcc,
                *M4_ARCH,
                "-nostdlib",
                "-nostartfiles",
                "-Wl,--no-warn-rwx-segments",
                "-Wl,-e,0",
                "-T",
                str(script),
                "-o",
                str(elf),
                *objs,
            ]
        )
        _run([objcopy, "-O", "ihex", "--only-section=.fa_tables", str(elf), str(out)])


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CodegenError(f"{Path(cmd[0]).name} failed: {proc.stderr.strip()[:2000]}")
