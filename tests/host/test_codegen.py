"""codegen: encoding, C text, MODEL layout against fa_tables.h, Intel HEX (parse and link)."""

import re
import shutil
import struct
import zlib

import numpy as np
import pytest

from flexarm import codegen
from flexarm.codegen import Table
from flexarm import paths

ROOT = paths.ROOT
HEADER = ROOT / "firmware" / "core" / "fa_tables.h"
HASH = "0123456789abcdef" + "0" * 48


def _table(name="u_ff", data=None, units=("V",)):
    if data is None:
        data = np.linspace(-1.5, 3.25, 11)[:, None]
    return Table(name, np.asarray(data, float), units, 1e-3, 0.0, "test", "test table")


# --- encoding -------------------------------------------------------------------------------

def test_c_float_literal_round_trips_every_kind_of_float32():
    rng = np.random.default_rng(1)
    bits = rng.integers(0, 2**32, 20000, dtype=np.uint64).astype(np.uint32)
    values = bits.view(np.float32)
    values = values[np.isfinite(values)]
    specials = np.array([0.0, -0.0, 1e-45, -1e-45, 1.1754942e-38, 3.4028235e38, 0.1, 1 / 3],
                        dtype=np.float32)
    for v in np.concatenate([values, specials]):
        lit = codegen.c_float(v)
        assert lit.endswith("f")
        back = np.float32(float(lit[:-1]))
        assert back.view(np.uint32) == v.view(np.uint32), (v, lit)


def _header(enc, config_hash="0" * 16):
    """fa_tables.h's CRC header, packed here field by field (schema 2)."""
    t = enc.table
    return (struct.pack("<IHHIII", 0x42415446, 2, enc.format, enc.id, enc.rows, enc.cols)
            + struct.pack("<3f", t.period_s, t.t0_s, enc.scale)
            + ",".join(t.units).encode().ljust(16, b"\0") + bytes.fromhex(config_hash[:16]))


def test_f32_crc_is_zlib_crc_of_header_and_little_endian_bytes():
    enc = codegen.encode(_table(data=np.array([[1.0, 2.0], [3.0, -4.5]]), units=("m", "m/s")))
    packed = struct.pack("<4f", 1.0, 2.0, 3.0, -4.5)
    assert len(_header(enc)) == 56
    assert enc.crc32 == zlib.crc32(packed, zlib.crc32(_header(enc)))
    assert enc.crc32 != zlib.crc32(packed)
    with_hash = codegen.encode(enc.table, "f32", HASH)
    assert with_hash.crc32 == zlib.crc32(packed, zlib.crc32(_header(enc, HASH))) != enc.crc32
    assert enc.raw.tobytes() == packed
    assert (enc.rows, enc.cols, enc.format, enc.scale) == (2, 2, codegen.FORMAT_F32, 1.0)


def test_q15_uses_full_range_and_reports_its_error():
    x = np.sin(np.linspace(0, 7, 2001))[:, None] * 3.7 - 0.2
    enc = codegen.encode(_table(data=x), "q15")
    raw = enc.raw.astype(int)
    assert enc.format == codegen.FORMAT_Q15 and enc.raw.dtype == np.dtype("<i2")
    assert np.max(np.abs(raw)) == 32767
    stored = np.float32(enc.scale) * raw.astype(np.float32) / np.float32(32768)
    err = np.max(np.abs(x[:, 0] - stored))
    assert err == pytest.approx(enc.max_error[0], rel=1e-12)
    # rounding to nearest: within half a step, plus the float32 evaluation of stored: f32(scale)
    # and the product each round by at most 2^-24 relative (raw and / 32768 are exact)
    assert err <= 0.5 * enc.scale / 32768 * (1 + 1e-6) + 2 * 2.0**-24 * np.max(np.abs(stored))
    assert enc.crc32 == zlib.crc32(struct.pack(f"<{raw.size}h", *raw), zlib.crc32(_header(enc)))


def test_q15_of_zeros_is_zero_with_unit_scale():
    enc = codegen.encode(_table(data=np.zeros((5, 1))), "q15")
    assert enc.scale == 1.0 and not np.any(enc.raw) and enc.max_error[0] == 0.0


def test_model_table_stays_f32_under_q15():
    flat = codegen.pack_model(_model())
    enc = codegen.encode(Table("model", flat[:, None], ("SI",), 0.0, 0.0, "t", "m"), "q15")
    assert enc.format == codegen.FORMAT_F32


@pytest.mark.parametrize("data, units, problem", [
    (np.array([[1.0], [np.nan]]), ("V",), "non-finite"),
    (np.array([[1e39]]), ("V",), "float32 range"),
    (np.ones((3, 2)), ("V", "V", "V"), "units"),
    (np.ones((3, 1)), ("0123456789abcdef",), "units"),
    (np.ones(3), ("V",), "rows, cols"),
])
def test_encode_rejects_bad_tables(data, units, problem):
    with pytest.raises(codegen.CodegenError, match=problem):
        codegen.encode(_table(data=data, units=units))


# --- MODEL layout ---------------------------------------------------------------------------

def _header_model_fields():
    """(name, float count) of fa_model_t, read from the contract header."""
    text = HEADER.read_text()
    consts = {k: int(v) for k, v in re.findall(r"#define (FA_MODEL_\w+)\s+(\d+)\b", text)}
    consts["FA_MODEL_MAX_STATE"] = 2 * consts["FA_MODEL_MAX_N"]
    body = re.search(r"typedef struct \{((?:(?!typedef).)*?)\} fa_model_t;", text, re.S).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    fields = []
    for decl in body.split(";"):
        decl = decl.strip()
        if not decl:
            continue
        assert decl.startswith("float "), decl
        for item in decl[len("float "):].split(","):
            m = re.fullmatch(r"\s*(\w+)\s*(?:\[(.*)\])?\s*", item)
            size = eval(m.group(2), {}, consts) if m.group(2) else 1
            fields.append((m.group(1), size))
    return fields


def test_model_layout_matches_fa_tables_h():
    ours = [(name, int(np.prod(shape))) for name, shape in codegen.MODEL_FIELDS]
    assert ours == _header_model_fields()
    assert codegen.MODEL_FLOATS == sum(n for _, n in ours)


def _model(n=2):
    s = 2 * n
    rng = np.random.default_rng(n)
    return {
        "n": n, "period_s": 1e-3, "A": rng.normal(size=(s, s)), "B": rng.normal(size=s), "E": rng.normal(size=(s, 2)),
        "C": rng.normal(size=(2, s)), "L": rng.normal(size=(s, 2)), "ay": rng.normal(size=s),
        "by": 2.0, "ew": [0.1, 0.2], "cy": rng.normal(size=n), "Kp": 100.0, "Kd": 20.0,
        "R": 2.0, "K_tau": 0.05, "K_b": 0.05, "r1": 0.01, "supply_V": 24.0, "slew_V_per_s": 1e4,
        "y_err_max": 0.01, "state_max": np.ones(s), "encoder_m_per_count": 1e-5,
        "strain_per_unit": 1e-6, "lambda": 0.3, "lambda0": 0.4,
        "ident_kp": 3.5, "ident_kd": 0.0, "ident_periods": 5.0, "ident_ramp_peak_V": 0.3,
        "ident_ramp_rate_V_per_s": 0.1, "ident_travel_max": 0.15, "ident_pause_s": 8.0,
    }


def test_pack_model_pads_top_left_and_unpacks():
    m = _model(2)
    back = codegen.unpack_model(codegen.pack_model(m))
    assert np.array_equal(back["A"][:4, :4], m["A"]) and not np.any(back["A"][4:, :]) \
        and not np.any(back["A"][:, 4:])
    assert np.array_equal(back["C"][:, :4], m["C"]) and not np.any(back["C"][:, 4:])
    assert np.array_equal(back["L"][:4], m["L"]) and not np.any(back["L"][4:])
    assert back["lambda0"] == 0.4 and back["n"] == 2.0


@pytest.mark.parametrize("change, problem", [
    ({"extra": 1.0}, "unknown"),
    ({"n": 6}, "model.n"),
    ({"A": np.ones((11, 11))}, "model.A"),
    ({"ew": np.ones((2, 2))}, "model.ew"),
])
def test_pack_model_rejects_bad_models(change, problem):
    m = _model(2) | change
    with pytest.raises(codegen.CodegenError, match=problem):
        codegen.pack_model(m)
    m = _model(2)
    del m["Kd"]
    with pytest.raises(codegen.CodegenError, match="missing"):
        codegen.pack_model(m)


# --- C text ---------------------------------------------------------------------------------

def test_table_source_carries_the_header_fields():
    enc = codegen.encode(_table())
    src = codegen.table_source(enc, HASH)
    assert f".crc32 = 0x{codegen.encode(_table(), 'f32', HASH).crc32:08X}u" in src
    assert ".config_hash = {0x01u, 0x23u, 0x45u, 0x67u, 0x89u, 0xABu, 0xCDu, 0xEFu}" in src
    assert ".id = FA_TABLE_U_FF" in src and '.units = "V"' in src
    assert src.count("FA_TABLE_SECTION") == 2
    values = re.search(r"_data\[11u \* 1u\] = \{(.*?)\};", src, re.S).group(1)
    nums = np.array([float(v.strip()[:-1]) for v in values.split(",") if v.strip()], np.float32)
    assert np.array_equal(nums, enc.raw)


def test_index_needs_every_table():
    enc = codegen.encode(_table())
    with pytest.raises(codegen.CodegenError, match="no table for id"):
        codegen.index_source([enc], HASH)


# --- Intel HEX ------------------------------------------------------------------------------

def test_parse_ihex_reads_records_and_rejects_bad_checksums():
    text = ":020000040802F0\n:0400000001020304F2\n:00000001FF\n"
    mem = codegen.parse_ihex(text)
    assert mem == {0x08020000: 1, 0x08020001: 2, 0x08020002: 3, 0x08020003: 4}
    with pytest.raises(ValueError, match="checksum"):
        codegen.parse_ihex(text.replace("F2", "F3"))
    with pytest.raises(ValueError, match="end-of-file"):
        codegen.parse_ihex(":0400000001020304F2\n")
    with pytest.raises(ValueError, match="byte count"):
        codegen.parse_ihex(":0500000001020304F1\n:00000001FF\n")


needs_arm = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                               reason="arm-none-eabi-gcc is not installed (make setup installs it)")


@needs_arm
@pytest.mark.parametrize("address", [0x08020000, 0x00300000])
def test_linked_hex_lies_at_address_and_its_crcs_hold(tmp_path, address):
    """Read the linked section back from the HEX alone: the directory at ADDR points at
    headers inside the section, and each header's CRC matches the data it points at."""
    import tomllib

    from flexarm import config
    from flexarm.commands.tables import FIRMWARE_INCLUDE, generate

    # the default arm on a coarse grid: the same tables, fewer rows
    data = tomllib.loads((ROOT / "host" / "configs" / "default.toml").read_text())
    data["task"]["end_time"] = 2.0
    data["inverse"].update(sample_period=1e-2, terms=100)
    data["loop"]["sample_period"] = 1e-2
    data["ident"]["f_max"] = 20.0  # below a quarter of the 100 Hz loop rate
    del data["sil"]        # its scenario bounds are for the default task's 3000 steps
    cfg = config.validate(data)
    encs, files = generate(cfg)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    codegen.link_hex(tmp_path, FIRMWARE_INCLUDE, address, tmp_path / "t.hex")
    start, image = codegen.ihex_image(codegen.parse_ihex((tmp_path / "t.hex").read_text()))
    assert start == address
    end = address + len(image)

    def word(a):
        return struct.unpack_from("<I", image, a - address)[0]

    by_id = {e.id: e for e in encs}
    for k in range(len(codegen.TABLE_IDS)):
        hdr = word(address + 4 * k)
        assert address <= hdr < end
        # fa_table_t on the M4: magic u32, schema u16, format u16, id, rows, cols u32,
        # period, t0, scale f32, units[16], crc32 u32, hash[8], data pointer u32; the CRC is
        # over the header without crc32 and pointer, then the data
        magic, schema, fmt, tid, rows, cols = struct.unpack_from("<IHHIII", image, hdr - address)
        crc, = struct.unpack_from("<I", image, hdr - address + 48)
        data = word(hdr + 60)
        e = by_id[k + 1]
        assert (magic, schema, fmt, tid, rows, cols) == (codegen.MAGIC, codegen.SCHEMA, e.format,
                                                          k + 1, e.rows, e.cols)
        size = e.raw.nbytes
        assert address <= data and data + size <= end
        blob = image[data - address:data - address + size]
        header = image[hdr - address:hdr - address + 48] + image[hdr - address + 52:hdr - address + 60]
        assert crc == e.crc32 == zlib.crc32(blob, zlib.crc32(header))
        assert bytes.fromhex(cfg.hash[:16]) == image[hdr - address + 52:hdr - address + 60]
