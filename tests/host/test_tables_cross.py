"""The Cortex-M4 image (`make -C firmware cross`): its table sector is byte for byte the HEX that
`flexarm tables --hex` links on its own, at the linker script's fixed address, and the image
boots from a sane vector table within the flash/RAM budget."""

import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from flexarm import codegen
from flexarm.commands.tables import FIRMWARE_INCLUDE
from flexarm import paths

ROOT = paths.ROOT
TABLES_ADDR = 0x08020000          # stm32f4.ld: flash sector 5

pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                                reason="arm-none-eabi-gcc is not installed (make setup installs it)")


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    build = tmp_path_factory.mktemp("fw")
    proc = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT / "firmware"),
                           "cross", f"BUILD={build}"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return build / "m4", proc.stdout


def _read(path: Path) -> tuple[int, bytes]:
    return codegen.ihex_image(codegen.parse_ihex(path.read_text()))


def test_table_sector_equals_the_standalone_tables_hex(image, tmp_path):
    m4, _ = image
    start, sector = _read(m4 / "fa_tables.hex")
    assert start == TABLES_ADDR
    codegen.link_hex(ROOT / "tables", FIRMWARE_INCLUDE, TABLES_ADDR, tmp_path / "t.hex")
    alone_start, alone = _read(tmp_path / "t.hex")
    assert (alone_start, alone) == (start, sector)
    # the directory comes first: five pointers into the sector
    ptrs = struct.unpack_from("<5I", sector, 0)
    assert all(TABLES_ADDR < p < TABLES_ADDR + len(sector) for p in ptrs)


def test_vector_table_and_budget(image):
    m4, out = image
    mem = codegen.parse_ihex((m4 / "flexarm-m4.hex").read_text())
    sp, reset = (int.from_bytes(bytes(mem[0x08000000 + 4 * k + i] for i in range(4)), "little")
                 for k in (0, 1))
    assert 0x20000000 < sp <= 0x20000000 + 32 * 1024 and sp % 8 == 0
    assert reset & 1 and 0x08000000 < reset < TABLES_ADDR   # Thumb code in the code sectors
    assert "cross: flash" in out and "over budget" not in out
    # the table sector of the full image holds exactly the tables' bytes, the code stays below
    start, sector = _read(m4 / "fa_tables.hex")
    in_sector = sorted(a for a in mem if TABLES_ADDR <= a < TABLES_ADDR + 128 * 1024)
    assert in_sector == list(range(start, start + len(sector)))
    assert bytes(mem[a] for a in in_sector) == sector
    assert min(mem) == 0x08000000 and max(mem) < TABLES_ADDR + len(sector)


def test_budget_check_fails_an_image_over_budget(image):
    """The same image against a 64 KiB flash budget: make cross must refuse it."""
    m4, _ = image
    proc = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT / "firmware"),
                           "cross", f"BUILD={m4.parent}", "M4_FLASH_MAX=65536"],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "over budget" in proc.stdout
