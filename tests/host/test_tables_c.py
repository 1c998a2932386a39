"""Freshly generated tables through the C contract test (tests/firmware/test_m4_tables.c),
compiled with the host C compiler: f32 and q15 both pass fa_crc32, the header and shape checks
(the committed tables go through it in `make test`, on the host and the Cortex-M4)."""

import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from flexarm import cli
from flexarm import paths

ROOT = paths.ROOT
UNITY = sorted(ROOT.glob(".venv/lib/python3*/site-packages/vyperling/c"))
CC = shutil.which("cc") or shutil.which("gcc")

pytestmark = pytest.mark.skipif(not UNITY or CC is None, reason="needs a C compiler and Unity (make setup)")


def _small_config(path: Path) -> Path:
    """The default arm on a 10 ms grid over 2 s (same code paths, few rows)."""
    text = (ROOT / "host" / "configs" / "default.toml").read_text()
    data = tomllib.loads(text)
    assert data["task"]["end_time"] == 3.0
    text = (text.replace("end_time = 3.0", "end_time = 2.0")
            .replace("sample_period = 1e-3", "sample_period = 1e-2")
            .replace("terms = 400", "terms = 100")
            .replace("f_max = 60.0", "f_max = 20.0"))  # ident: below a quarter of the 100 Hz loop rate
    cfg = path / "small.toml"
    cfg.write_text(text)
    assert tomllib.loads(text)["loop"]["sample_period"] == 1e-2
    assert tomllib.loads(text)["ident"]["f_max"] == 20.0
    return cfg


@pytest.mark.parametrize("fmt", ["f32", "q15"])
def test_generated_tables_pass_the_c_contract_test(tmp_path, fmt):
    # tests/firmware/test_m4_tables.c includes ../../tables/*.c: rebuild that layout in tmp
    (tmp_path / "tests" / "firmware").mkdir(parents=True)
    shutil.copy(ROOT / "tests" / "firmware" / "test_m4_tables.c", tmp_path / "tests" / "firmware")
    cfg = _small_config(tmp_path)
    assert cli.main(["tables", str(cfg), "--out", str(tmp_path / "tables"), "--format", fmt]) == 0
    exe = tmp_path / "t"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1",
                    "-I", str(ROOT / "firmware" / "core"), "-I", str(UNITY[0]), "-o", str(exe),
                    str(tmp_path / "tests" / "firmware" / "test_m4_tables.c"),
                    str(ROOT / "firmware" / "core" / "crc32.c"), str(UNITY[0] / "unity.c")],
                   check=True, capture_output=True, text=True)
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout
    assert "6 Tests 0 Failures" in run.stdout
    if fmt == "q15":
        assert "int16_t fa_table_u_ff_data" in (tmp_path / "tables" / "fa_table_u_ff.c").read_text()
