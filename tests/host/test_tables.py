"""`flexarm tables`: committed tables/ = make tables, determinism, all-or-nothing output,
Q15 reporting, the sources of the tables."""

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from flexarm import cli, codegen, config, inversion, pipeline

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "host" / "configs" / "default.toml"
COMMITTED = ROOT / "tables"


def _toml(data: dict) -> str:
    """Minimal TOML writer for the flat configs (kind + sections of scalars)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        return repr(v)
    lines = [f"kind = {val(data['kind'])}"]
    for sec, fields in data.items():
        if sec == "kind":
            continue
        lines.append(f"\n[{sec}]")
        lines += [f"{k} = {val(v)}" for k, v in fields.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def small_config(tmp_path_factory):
    """The default arm on a coarse grid (10 ms, 2 s): same code paths, a fraction of the cost."""
    data = tomllib.loads(DEFAULT.read_text())
    data["task"]["end_time"] = 2.0
    data["inverse"]["sample_period"] = 1e-2
    data["inverse"]["terms"] = 100
    data["loop"]["sample_period"] = 1e-2
    path = tmp_path_factory.mktemp("cfg") / "small.toml"
    path.write_text(_toml(data))
    return path


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


def test_committed_tables_are_what_make_tables_writes(tmp_path):
    """Fails when tables/ drifts from the default config or the code: run `make tables`."""
    out = tmp_path / "tables"
    assert cli.main(["tables", str(DEFAULT), "--out", str(out)]) == 0
    fresh, committed = _files(out), _files(COMMITTED)
    assert sorted(fresh) == sorted(committed)
    stale = [name for name in fresh if fresh[name] != committed[name]]
    why = ("the default config changed" if json.loads(fresh["manifest.json"])["config_hash"]
           != json.loads(committed["manifest.json"])["config_hash"] else "the producing code changed")
    assert not stale, f"tables/ is stale ({why}; {', '.join(stale)}): run `make tables` and commit"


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
    assert [t["id"] for t in man["tables"]] == [1, 2, 3, 4, 5]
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
        assert f"{t['name']:<11} q15" in printed


# --- sources ----------------------------------------------------------------------------------

def test_every_table_comes_from_its_real_source(small_config):
    """No stand-in is left: each table names the host module that produced it."""
    expected = {"u_ff": "flexarm.beam.inverse_dynamics", "w_b_ref": "flexarm.beam.inverse_dynamics",
                "y_ref": "flexarm.beam.inverse_dynamics", "correction": "flexarm.statics.rack_base_correction",
                "model": "flexarm.inversion.firmware_model"}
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
