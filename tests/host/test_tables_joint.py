"""`flexarm tables` on a dh_arm config: the serial arm's joint set (joint_setpoint, joint_nominal,
joint_limits) under the rack tables' contract (header, CRC over header and data, config hash,
manifest, section, Q15, HEX), and the refusals (no schedule, more than 8 joints, other kinds)."""

import json
import shutil
import struct
import tomllib
import zlib

import numpy as np
import pytest

from flexarm import cli, codegen, config, pipeline
from flexarm import statics as S
from flexarm.codegen import Table
from flexarm.commands.tables import FIRMWARE_INCLUDE, generate
from flexarm.paths import CONFIGS
from flexarm.sil.runner import dump_toml

FIVE = CONFIGS / "bicchi_5dof.toml"
THREE = CONFIGS / "bicchi_3dof.toml"


def _data(path):
    return tomllib.loads(path.read_text())


def _write(tmp_path, data, name="arm.toml"):
    path = tmp_path / name
    path.write_text(dump_toml(config.validate(data).to_dict()))
    return path


def _tables(capsys, *args):
    code = cli.main(["tables", *map(str, args), "--numeric-env", "native"])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("path, n", [(THREE, 3), (FIVE, 5)])
def test_joint_tables_hold_the_schedule_corrections(path, n):
    cfg = config.load(path)
    encs, files = generate(cfg)
    by = {e.table.name: e for e in encs}
    assert set(by) == set(codegen.JOINT_TABLE_IDS)
    sc = S.dh_joint_corrections(cfg)
    sp, nom, lim = by["joint_setpoint"], by["joint_nominal"], by["joint_limits"]
    assert (sp.rows, sp.cols) == (sc.t.size, n) == (nom.rows, nom.cols)
    # f32 storage: each value is the float32 nearest to what statics computed
    assert np.array_equal(sp.raw.reshape(sp.rows, n), sc.q_corrected.astype(np.float32))
    assert np.array_equal(nom.raw.reshape(nom.rows, n), sc.q_nominal.astype(np.float32))
    assert (lim.rows, lim.cols) == (1, n)
    assert np.all(lim.raw == np.float32(cfg.schedule.tracking_error_max_rad))
    for e in encs:
        t = e.table
        assert np.float32(t.period_s) == np.float32(cfg.schedule.sample_period)
        assert t.t0_s == cfg.waypoint[0].time
        assert codegen.units_field(t) == "r" * n
        # the CRC covers the header fields and the data, as for the rack tables
        head = codegen.header_bytes(t, e.format, e.scale, e.rows, e.cols, cfg.hash)
        assert e.crc32 == zlib.crc32(e.raw.tobytes(), zlib.crc32(head)) & 0xFFFFFFFF
        assert head[32:48] == ("r" * n).encode().ljust(16, b"\0")
    src = files["fa_table_joint_setpoint.c"]
    assert ".id = FA_TABLE_JOINT_SETPOINT," in src and f'.units = "{"r" * n}",' in src
    assert "FA_TABLE_SECTION" in src
    idx = files["fa_tables_index.c"]
    assert "const fa_table_t *const fa_joint_tables[FA_JOINT_TABLE_COUNT]" in idx
    assert idx.index("&fa_table_joint_setpoint") < idx.index("&fa_table_joint_nominal") < idx.index(
        "&fa_table_joint_limits"
    )
    man = json.loads(files["manifest.json"])
    assert man["config_hash"] == cfg.hash and man["section"] == ".fa_tables"
    assert [t["id"] for t in man["tables"]] == [16, 17, 18]
    assert man["tables"][0]["units"] == ["rad"] * n
    assert man["tables"][0]["notes"]["V_max"] < 1e-12


def test_the_last_rows_are_the_papers_case(bicchi):
    """The schedules end on a hold of the paper's case: the last corrected row is the solution
    of `flexarm correct` (same solver, same start) to float32."""
    for n in (3, 5):
        cfg, _arm = bicchi(n)
        encs, _ = generate(cfg)
        sp = next(e for e in encs if e.table.name == "joint_setpoint")
        last = sp.raw.reshape(sp.rows, n)[-1].astype(float)
        q = S.correct_config(cfg).q_final
        assert np.all(np.abs(last - q) <= np.abs(q) * 2.0**-24 + 1e-12)


def test_mixed_joints_carry_one_unit_letter_each(tmp_path):
    data = _data(THREE)
    data["joint"][1]["type"] = "prismatic"
    data["schedule"]["tracking_error_max_m"] = 0.002
    cfg = config.load(_write(tmp_path, data))
    encs, files = generate(cfg)
    lim = next(e for e in encs if e.table.name == "joint_limits")
    assert codegen.units_field(lim.table) == "rmr"
    assert lim.raw.tolist() == [np.float32(0.01), np.float32(0.002), np.float32(0.01)]
    assert '.units = "rmr",' in files["fa_table_joint_limits.c"]


def test_q15_joint_tables_report_their_error():
    cfg = config.load(FIVE)
    encs, files = generate(cfg, "q15")
    sp = next(e for e in encs if e.table.name == "joint_setpoint")
    assert sp.format == codegen.FORMAT_Q15
    q = S.dh_joint_corrections(cfg).q_corrected
    stored = codegen._stored(sp)
    # round to nearest on a grid of scale / 32768, the scale itself a float32 of max|q|
    assert np.max(np.abs(stored - q)) <= 0.5 * sp.scale / 32768 * (1 + 1e-6) + 2 * 2.0**-24 * np.abs(q).max()
    assert np.allclose(sp.max_error, np.max(np.abs(stored - q), axis=0))
    assert "FA_FORMAT_Q15" in files["fa_table_joint_setpoint.c"]


def test_the_cli_writes_the_set_and_is_deterministic(capsys, tmp_path):
    code, out, err = _tables(capsys, FIVE, "--out", tmp_path / "a")
    assert code == 0, err
    assert "joint_setpoint" in out and "tables: 3 tables" in err
    code, _, err = _tables(capsys, FIVE, "--out", tmp_path / "b")
    assert code == 0, err
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    assert len(names) == 2 * 3 + 3
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def _refused(capsys, tmp_path, path, words):
    out = tmp_path / "out"
    code, stdout, err = _tables(capsys, path, "--out", out)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and all(w in lines[0] for w in words), err
    assert not out.exists()


def test_no_schedule_is_one_line_and_nothing_written(capsys, tmp_path):
    data = _data(THREE)
    del data["schedule"], data["waypoint"]
    _refused(capsys, tmp_path, _write(tmp_path, data), ("no [schedule]",))


def test_more_than_eight_joints_is_one_line_and_nothing_written(capsys, tmp_path):
    data = _data(THREE)
    data["joint"] = [dict(data["joint"][0]) for _ in range(9)]
    for w in data["waypoint"]:
        w["setpoint"] = [0.0] * 9
    _refused(capsys, tmp_path, _write(tmp_path, data), ("9 joints", "at most 8"))
    # eight is the most the firmware streams, and it is written
    data["joint"] = data["joint"][:8]
    for w in data["waypoint"]:
        w["setpoint"] = [0.0] * 8
    cfg = config.load(_write(tmp_path, data, "eight.toml"))
    assert pipeline.joint_refusal(cfg) is None


def test_a_config_of_another_kind_is_refused(capsys, tmp_path):
    _refused(capsys, tmp_path, CONFIGS / "deluca_uniform.toml", ("spring_link",))


def test_a_jump_beyond_the_tracking_bound_is_refused(tmp_path):
    data = _data(THREE)
    data["schedule"]["tracking_error_max_rad"] = 1e-4  # the corrections move ~4e-4 rad a sample
    cfg = config.load(_write(tmp_path, data))
    with pytest.raises(codegen.CodegenError, match="joint_setpoint: joint 1 steps by .* tracking bound"):
        generate(cfg)


def _joint_set(rows=4, cols=3, **changes):
    q = np.linspace(0.0, 1e-3, rows)[:, None] * np.ones(cols)
    parts = {
        "joint_setpoint": Table("joint_setpoint", q, ("rad",) * cols, 0.01, 0.0, "t", "t"),
        "joint_nominal": Table("joint_nominal", 0 * q, ("rad",) * cols, 0.01, 0.0, "t", "t"),
        "joint_limits": Table("joint_limits", np.full((1, cols), 0.01), ("rad",) * cols, 0.01, 0.0, "t", "t"),
    }
    for name, table in changes.items():
        parts[name] = table
    return [codegen.encode(t) for t in parts.values() if t is not None]


def test_check_set_refuses_what_the_firmware_refuses():
    codegen.check_set(_joint_set())
    bad = {
        "missing": dict(joint_limits=None),
        "joints .* differ": dict(joint_nominal=Table("joint_nominal", np.zeros((4, 2)), ("rad",) * 2, 0.01, 0, "", "")),
        "rows": dict(joint_nominal=Table("joint_nominal", np.zeros((3, 3)), ("rad",) * 3, 0.01, 0, "", "")),
        "one": dict(joint_limits=Table("joint_limits", np.full((2, 3), 0.01), ("rad",) * 3, 0.01, 0, "", "")),
        "> 0": dict(joint_limits=Table("joint_limits", np.zeros((1, 3)), ("rad",) * 3, 0.01, 0, "", "")),
        "period": dict(joint_limits=Table("joint_limits", np.full((1, 3), 0.01), ("rad",) * 3, 0.02, 0, "", "")),
    }
    for match, change in bad.items():
        with pytest.raises(codegen.CodegenError, match=match):
            codegen.check_set(_joint_set(**change))


def test_encode_refuses_tables_that_do_not_fit():
    with pytest.raises(codegen.CodegenError, match="at most 8"):
        codegen.encode(Table("joint_setpoint", np.zeros((2, 9)), ("rad",) * 9, 0.01, 0.0, "", ""))
    with pytest.raises(codegen.CodegenError, match="rad or m"):
        codegen.encode(Table("joint_setpoint", np.zeros((2, 2)), ("rad", "deg"), 0.01, 0.0, "", ""))
    with pytest.raises(codegen.CodegenError, match="2 units for 3 joints"):
        codegen.encode(Table("joint_setpoint", np.zeros((2, 3)), ("rad", "m"), 0.01, 0.0, "", ""))


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="needs arm-none-eabi-gcc")
def test_hex_of_the_joint_set_holds_the_directory_first(tmp_path):
    cfg = config.load(FIVE)
    encs, files = generate(cfg)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    address = 0x08020000
    codegen.link_hex(tmp_path, FIRMWARE_INCLUDE, address, tmp_path / "t.hex")
    start, image = codegen.ihex_image(codegen.parse_ihex((tmp_path / "t.hex").read_text()))
    assert start == address
    by_id = {e.id: e for e in encs}
    for k, tid in enumerate(sorted(by_id)):
        hdr = struct.unpack_from("<I", image, 4 * k)[0] - address
        magic, schema, fmt, got, rows, cols = struct.unpack_from("<IHHIII", image, hdr)
        e = by_id[tid]
        assert (magic, schema, got, rows, cols) == (codegen.MAGIC, codegen.SCHEMA, tid, e.rows, e.cols)
        (crc,) = struct.unpack_from("<I", image, hdr + 48)
        assert crc == e.crc32
