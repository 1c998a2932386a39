"""Flash and RAM of the Cortex-M4 (STM32F4) image: builds it with `make -C firmware cross`
and prints its allocated sections (arm-none-eabi-size -A), the tables' share of the flash, and
the totals against the budget (256 KiB flash, 32 KiB RAM), then runs the image's smoke build on
QEMU. Non-zero when over budget, when the smoke run fails or the cross tool chain is missing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

from ..paths import FIRMWARE_BUILD, ROOT

BUILD = FIRMWARE_BUILD
ELF = BUILD / "m4" / "flexarm-m4.elf"
FLASH_MAX, RAM_MAX = 256 * 1024, 32 * 1024
RAM_BASE = 0x20000000


def sections(elf: Path) -> list[tuple[str, int, int]]:
    """(name, size, address) of the allocated sections of an ELF (size -A)."""
    out = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            name, size, addr = parts[0], int(parts[1]), int(parts[2])
            if size and addr:
                rows.append((name, size, addr))
    return rows


def main() -> int:
    if shutil.which("arm-none-eabi-gcc") is None:
        print("cross: arm-none-eabi-gcc not installed (make setup)")
        return 1
    build = subprocess.run(
        ["make", "--no-print-directory", "-s", "-C", str(ROOT / "firmware"), "cross", f"BUILD={BUILD}"],
        capture_output=True,
        text=True,
    )
    if build.returncode != 0:
        print(build.stdout[-2000:] + build.stderr[-2000:])
        return 1
    rows = sections(ELF)
    flash = sum(s for n, s, a in rows if a < RAM_BASE) + sum(s for n, s, a in rows if n == ".data")
    ram = sum(s for n, s, a in rows if a >= RAM_BASE)
    print(f"{'section':<12} {'bytes':>8} {'address':>12}  region")
    for name, size, addr in rows:
        region = "RAM" if addr >= RAM_BASE else "flash"
        if name == ".data":
            region = "RAM + flash (initial values)"
        print(f"{name:<12} {size:>8} {addr:#12x}  {region}")
    tables = sum(s for n, s, a in rows if n == ".fa_tables")
    print(f"\n{'total':<12} {'bytes':>8} {'KiB':>8} {'budget KiB':>11} {'use':>6}")
    print(f"{'flash':<12} {flash:>8} {flash / 1024:>8.1f} {FLASH_MAX // 1024:>11} {flash / FLASH_MAX:>6.1%}")
    print(f"{'  code':<12} {flash - tables:>8} {(flash - tables) / 1024:>8.1f}")
    print(f"{'  tables':<12} {tables:>8} {tables / 1024:>8.1f}")
    print(f"{'RAM':<12} {ram:>8} {ram / 1024:>8.1f} {RAM_MAX // 1024:>11} {ram / RAM_MAX:>6.1%}")
    manifest = ROOT / "tables" / "manifest.json"
    if manifest.exists():
        print(f"\n{'table':<11} {'format':>6} {'rows':>6} {'cols':>4} {'data bytes':>10}")
        for t in json.loads(manifest.read_text())["tables"]:
            print(f"{t['name']:<11} {t['format']:>6} {t['rows']:>6} {t['cols']:>4} {t['bytes']:>10}")
    smoke_ok = smoke()
    return 0 if flash <= FLASH_MAX and ram <= RAM_MAX and smoke_ok else 1


def smoke() -> bool:
    """Run the image's smoke builds on QEMU netduinoplus2 (feed-forward, and the IDENT mode) and
    print what they measured (the last COMMAND against u_ff or the excitation, the stack high-water
    mark, the instructions of a poll and step)."""
    return all(
        [
            _smoke(BUILD / "m4" / "flexarm-m4-smoke.elf", "feed-forward"),
            _smoke(BUILD / "m4" / "flexarm-m4-smoke-ident.elf", "IDENT mode"),
        ]
    )


def _smoke(elf: Path, what: str) -> bool:
    build = subprocess.run(
        ["make", "--no-print-directory", "-s", "-C", str(ROOT / "firmware"), str(elf), f"BUILD={BUILD}"],
        capture_output=True,
        text=True,
    )
    if build.returncode != 0:
        print(build.stdout[-2000:] + build.stderr[-2000:])
        return False
    env = dict(os.environ, QEMU_MACHINE="netduinoplus2")
    run = subprocess.run(
        ["sh", str(ROOT / "firmware" / "port" / "cortex-m4" / "qemu-run"), str(elf)],
        capture_output=True,
        text=True,
        env=env,
    )
    print(f"\nsmoke run of the image on QEMU netduinoplus2 (scripted host, {what}):")
    for line in run.stdout.splitlines():
        if line.startswith("smoke:") or "Tests" in line:
            print("  " + line)
    return run.returncode == 0


if __name__ == "__main__":
    raise SystemExit(main())
