"""`flexarm tables`: committed tables/ = make tables, determinism, all-or-nothing output,
Q15 reporting, the sources of the tables."""

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from flexarm import cli, codegen, config, inversion, numenv, pipeline
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"
COMMITTED = ROOT / "tables"


def _toml(data: dict) -> str:
    """The config back as TOML (the SIL's writer: flat sections, and [robust]'s inline tables)."""
    from flexarm.sil.runner import dump_toml

    return dump_toml(data)


@pytest.fixture(scope="module")
def small_config(tmp_path_factory):
    """The default arm on a coarse grid (10 ms, 2 s): same code paths, a fraction of the cost."""
    data = tomllib.loads(DEFAULT.read_text())
    data["task"]["end_time"] = 2.0
    data["inverse"]["sample_period"] = 1e-2
    data["inverse"]["terms"] = 100
    data["loop"]["sample_period"] = 1e-2
    data["ident"]["f_max"] = 20.0  # below a quarter of the 100 Hz loop rate
    del data["sil"]        # its scenario bounds are for the default task's 3000 steps
    path = tmp_path_factory.mktemp("cfg") / "small.toml"
    path.write_text(_toml(data))
    return path


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


# Outer numeric environments of the matrix: numpy's AVX-512 and AVX2 paths switched off in
# turn, older and newer OpenBLAS core types, 1 and 2 BLAS threads, libm without FMA. The tables
# command computes in a child with the pin of flexarm.numenv, so each must give the same bytes.
NUMERIC_ENVS = {
    "as-is": {},
    "no-avx512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_NUM_THREADS": "2"},
    "no-avx2": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
                "OPENBLAS_NUM_THREADS": "1"},
    "sandybridge-blas": {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "2",
                         "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-FMA"},
}

_FLOAT = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?f\b")
_CRC = re.compile(r"0x[0-9A-Fa-f]{8}u?")


def _float32_ulps(a: float, b: float) -> int:
    """Distance of two float32 values in units in the last place."""
    ia, ib = (int(np.array(x, np.float32).view(np.int32)) for x in (a, b))
    ia, ib = (i if i >= 0 else -(i & 0x7FFFFFFF) for i in (ia, ib))   # monotone integer order
    return abs(ia - ib)


def _json_close(a, b, rel: float) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        keys = set(a) - {"crc32", "numeric_environment"}
        return keys == set(b) - {"crc32", "numeric_environment"} and all(
            _json_close(a[k], b[k], rel) for k in keys)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_json_close(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) <= rel * max(abs(a), abs(b))
    return a == b


def tables_close(fresh: dict[str, bytes], committed: dict[str, bytes]) -> list[str]:
    """Files that differ by more than other numeric environments can explain (where byte
    identity is not promised, e.g. aarch64). float64 results move by ~1e-11 relative across
    environments (Hosono's round-off, about e^a eps), so: every stored float32 within 1 ulp,
    every other character equal but the CRCs, manifest numbers within 1e-9 relative."""
    bad = [n for n in set(fresh) ^ set(committed)]
    for name in set(fresh) & set(committed):
        a, b = fresh[name].decode(), committed[name].decode()
        if name == "manifest.json":
            ok = _json_close(json.loads(a), json.loads(b), 1e-9)
        else:
            fa, fb = _FLOAT.findall(a), _FLOAT.findall(b)
            ok = (len(fa) == len(fb)
                  and _CRC.sub("CRC", _FLOAT.sub("F", a)) == _CRC.sub("CRC", _FLOAT.sub("F", b))
                  and all(_float32_ulps(float(x[:-1]), float(y[:-1])) <= 1 for x, y in zip(fa, fb)))
        if not ok:
            bad.append(name)
    return sorted(bad)


@pytest.mark.parametrize("env_name", NUMERIC_ENVS)
def test_committed_tables_are_what_make_tables_writes(tmp_path, env_name):
    """Fails when tables/ drifts from the default config or the code: run `make tables`.
    Byte for byte on x86-64, in each outer numeric environment of the matrix."""
    out = tmp_path / "tables"
    env = {**os.environ, **NUMERIC_ENVS[env_name]}
    r = subprocess.run([sys.executable, "-m", "flexarm", "tables", str(DEFAULT), "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    fresh, committed = _files(out), _files(COMMITTED)
    assert sorted(fresh) == sorted(committed)
    why = ("the default config changed" if json.loads(fresh["manifest.json"])["config_hash"]
           != json.loads(committed["manifest.json"])["config_hash"] else "the producing code changed")
    if numenv.is_x86_64():
        stale = [name for name in fresh if fresh[name] != committed[name]]
    else:
        stale = tables_close(fresh, committed)
    assert not stale, f"tables/ is stale ({why}; {', '.join(stale)}): run `make tables` and commit"


def test_tolerant_comparison_takes_one_ulp_and_nothing_more():
    """The comparison used where byte identity is not promised: it must pass a 1-ulp move of
    a stored float (and the CRC that changes with it) and refuse 2 ulps or a changed shape."""
    committed = _files(COMMITTED)
    assert tables_close(committed, committed) == []
    src = committed["fa_table_y_ref.c"].decode()
    value = _FLOAT.findall(src)[40]
    x = np.float32(float(value[:-1]))

    def moved(ulps: int) -> dict[str, bytes]:
        y = x.view(np.int32) + np.int32(ulps)
        text = src.replace(value, f"{np.array(y, np.int32).view(np.float32).item()!r}f", 1)
        text = _CRC.sub("0x12345678u", text, count=1)
        return {**committed, "fa_table_y_ref.c": text.encode()}

    assert tables_close(moved(1), committed) == []
    assert tables_close(moved(2), committed) == ["fa_table_y_ref.c"]
    fewer = src.replace(value + ",", "", 1).encode()
    assert tables_close({**committed, "fa_table_y_ref.c": fewer}, committed) == ["fa_table_y_ref.c"]
    man = json.loads(committed["manifest.json"])
    man["tables"][0]["max_abs"][0] *= 1 + 1e-8
    assert tables_close({**committed, "manifest.json": json.dumps(man).encode()}, committed) == ["manifest.json"]


def test_an_up_to_date_folder_is_left_untouched(tmp_path, small_config):
    out = tmp_path / "t"
    assert cli.main(["tables", str(small_config), "--out", str(out)]) == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    for p in out.iterdir():
        os.utime(p, ns=(1, 1))          # a time no rewrite would leave
    assert cli.main(["tables", str(small_config), "--out", str(out)]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == dict.fromkeys(before, 1)
    # a changed file is not up to date: the run rewrites it
    (out / "fa_table_u_ff.c").write_text("/* edited */\n")
    assert cli.main(["tables", str(small_config), "--out", str(out)]) == 0
    assert (out / "fa_table_u_ff.c").read_text() != "/* edited */\n"


def test_native_numeric_environment_is_recorded_as_unpinned(tmp_path, small_config):
    out = tmp_path / "t"
    assert cli.main(["tables", str(small_config), "--out", str(out), "--numeric-env", "native"]) == 0
    env = json.loads((out / "manifest.json").read_text())["numeric_environment"]
    assert env["pinned"] == {} and env["numpy"] == np.__version__


def test_same_config_gives_byte_identical_files(tmp_path, small_config):
    for k in (1, 2):
        assert cli.main(["tables", str(small_config), "--out", str(tmp_path / f"t{k}")]) == 0
    first, second = _files(tmp_path / "t1"), _files(tmp_path / "t2")
    assert first == second and len(first) == 2 * len(codegen.TABLE_IDS) + 3


def test_manifest_matches_the_c_headers(tmp_path, small_config):
    out = tmp_path / "t"
    assert cli.main(["tables", str(small_config), "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    cfg = config.load(small_config)
    assert man["config_hash"] == cfg.hash
    assert [t["id"] for t in man["tables"]] == [1, 2, 3, 4, 5, 6]
    for t in man["tables"]:
        src = (out / f"fa_table_{t['name']}.c").read_text()
        assert f".crc32 = {t['crc32']}u" in src
        assert t["source"] == "stand-in" or not t["source_detail"].startswith("stand-in")
        assert t["source"] == t["source_detail"] or t["source"] == "stand-in"
    rows = {t["name"]: t["rows"] for t in man["tables"]}
    assert rows["u_ff"] == rows["y_ref"] == round(2.0 / 1e-2) + 1
    assert rows["model"] == codegen.MODEL_FLOATS


def test_bad_config_exits_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT.read_text().replace("length = 0.5", "length = -0.5"))
    out = tmp_path / "out"
    assert cli.main(["tables", str(bad), "--out", str(out)]) == 2
    assert "beam.length" in capsys.readouterr().err
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["bad.toml"]


def test_a_run_removes_files_of_an_earlier_run(tmp_path, small_config):
    out = tmp_path / "t"
    out.mkdir()
    (out / "fa_tables.hex").write_text(":00000001FF\n")     # HEX of some earlier tables
    (out / "fa_table_old.c").write_text("/* a table that is gone */\n")
    (out / "notes.txt").write_text("not ours")
    assert cli.main(["tables", str(small_config), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert "fa_tables.hex" not in names and "fa_table_old.c" not in names
    assert "notes.txt" in names and "fa_table_u_ff.c" in names


def test_bad_hex_address_is_a_usage_error(tmp_path, small_config, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        cli.main(["tables", str(small_config), "--out", str(out), "--hex", "0x08020001"])
    assert exc.value.code == 2 and not out.exists()


def test_q15_reports_worst_error_per_column(tmp_path, small_config, capsys):
    out = tmp_path / "q"
    assert cli.main(["tables", str(small_config), "--out", str(out), "--format", "q15"]) == 0
    man = json.loads((out / "manifest.json").read_text())
    printed = capsys.readouterr().out
    for t in man["tables"]:
        if t["name"] == "model":
            assert t["format"] == "f32"
            continue
        assert t["format"] == "q15"
        for err, peak in zip(t["max_quantisation_error"], t["max_abs"]):
            # half a step of a full scale that covers the whole table, plus the float32
            # evaluation of scale * raw / 32768 (a few ulps of the largest value)
            assert err <= 0.5 * t["scale"] / 32768 + 2.0**-22 * max(t["max_abs"])
            assert peak <= t["scale"]
        assert "int16_t fa_table_" + t["name"] in (out / f"fa_table_{t['name']}.c").read_text()
        assert f"{t['name']:<14} q15" in printed


# --- sources ----------------------------------------------------------------------------------

def test_every_table_comes_from_its_real_source(small_config):
    """No stand-in is left: each table names the host module that produced it."""
    expected = {"u_ff": "flexarm.beam.inverse_dynamics", "w_b_ref": "flexarm.beam.inverse_dynamics",
                "y_ref": "flexarm.beam.inverse_dynamics", "correction": "flexarm.statics.rack_base_correction",
                "model": "flexarm.inversion.firmware_model", "ident": "flexarm.ident.excitation.multisine"}
    tables = pipeline.collect(config.load(small_config))
    assert [t.name for t in tables] == list(expected)
    for t in tables:
        assert t.source.startswith(expected[t.name]), (t.name, t.source)


def test_lambda_above_lambda0_exits_2_and_writes_nothing(tmp_path, small_config, capsys):
    cfg_text = small_config.read_text().replace('lambda = 0.15', 'lambda = 0.95')
    assert "lambda = 0.95" in cfg_text
    bad = tmp_path / "unstable.toml"
    bad.write_text(cfg_text)
    out = tmp_path / "out"
    assert cli.main(["tables", str(bad), "--out", str(out)]) == 2
    assert "lambda0" in capsys.readouterr().err
    assert not out.exists()


def test_y_ref_is_what_firmware_references_gives(small_config):
    """Two sources of the lambda-output reference agree: the exact inverse's y at lambda (the
    table, on the common grid) and inversion.firmware_references (its own call)."""
    cfg_small = config.load(small_config)
    tables = {t.name: t for t in pipeline.collect(cfg_small)}
    table, corr = tables["y_ref"], tables["correction"]
    r = inversion.firmware_references(cfg_small)
    theirs = np.stack([r["y"], r["yd"], r["ydd"]], axis=1)
    assert table.data.shape == theirs.shape
    assert np.max(np.abs(corr.data)) > 1e-4          # a loaded task: the split is not trivial
    # the firmware tracks y_ref + correction: that sum is the exact reference
    table.data[:, 0] += corr.data[:, 0]
    scale = np.max(np.abs(theirs), axis=0)
    assert np.all(np.max(np.abs(table.data - theirs), axis=0) <= 1e-12 * scale)


def test_hex_option_writes_the_section_at_the_address(tmp_path, small_config):
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc is not installed (make setup installs it)")
    out = tmp_path / "t"
    assert cli.main(["tables", str(small_config), "--out", str(out), "--hex", "0x08040000"]) == 0
    start, image = codegen.ihex_image(codegen.parse_ihex((out / "fa_tables.hex").read_text()))
    man = json.loads((out / "manifest.json").read_text())
    assert start == 0x08040000
    # directory + five headers (64 bytes each on the M4) + the data of every table
    assert len(image) >= 4 * 5 + 64 * 5 + sum(t["bytes"] for t in man["tables"])
