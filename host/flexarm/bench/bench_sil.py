"""SIL speed: lockstep real-time factor (simulated s per wall s) of the default task at 1 kHz.

Runs the feed-forward lockstep run on the C plant node and on the Python reference node side by
side, and the real-time run (Python node), with `flexarm sil` on the bus this machine has: a
native vcan0/can0 when there is one, else the throwaway VM (one boot for all three). In the VM
three numbers are reported per run: the RTF on the guest's clock (instruction-counted, 1 ns per
instruction: "a 1 GIPS CPU"), the host-wall RTF of the task's steps alone (START to the end of
the task, timed on the host from console marks: the lockstep RTF the goal is about) and the
host-wall RTF of the whole scenario (plant set-up, firmware start, hand-shake, checks, report).
Goal: lockstep RTF >= 1 in the VM at 1 kHz on the host's wall clock.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from ..sil import runner, vm

OUT = runner.ROOT / "build" / "bench-sil"
CONFIG = runner.ROOT / "host" / "configs" / "default.toml"
RUNS = ["ff", "ff@python", "realtime"]


def _fmt(v, spec="{:.3f}"):
    return spec.format(v) if v is not None else "-"


def _rows(out: Path, native: bool) -> list[list[str]]:
    top = json.loads((out / "report.json").read_text())
    rows = []
    for name in RUNS:
        r = json.loads((out / top["scenario_reports"][name]).read_text())
        loop = r.get("host_loop_real_time_factor")
        whole = r.get("host_real_time_factor")
        rows.append(
            [
                name,
                r["plant_node"],
                r["timing"],
                str(r["steps"]),
                f"{r['real_time_factor']:.2f}",
                "= bus clock" if native else _fmt(loop),
                "= bus clock" if native else _fmt(whole),
                str(r["deadline_misses"]),
                f"{1e3 * top['bus_roundtrip']['median_s']:.3f}",
            ]
        )
    return rows


def main() -> int:
    head = [
        "run",
        "plant node",
        "timing",
        "steps",
        "RTF (bus clock)",
        "RTF (host wall, steps)",
        "RTF (host wall, scenario)",
        "deadline misses",
        "round trip ms",
    ]
    subprocess.run(
        [
            "make",
            "--no-print-directory",
            "-C",
            str(runner.ROOT / "firmware"),
            "linux",
            "plant-node",
            f"BUILD={runner.ROOT / 'build' / 'firmware'}",
        ],
        check=True,
        capture_output=True,
    )
    native = vm.native_interface()
    runner.run(CONFIG, RUNS, OUT, bus=native, echo=lambda line: None)
    rows = _rows(OUT, native is not None)
    if native is None:
        rows.append(["-", "-", "-", "-", "-", "-", "-", "-", "native vcan: not available (no CAN in this kernel)"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    for r in [head] + rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print("goal: lockstep RTF >= 1 in the VM at 1 kHz on the host wall clock (column 'host wall, steps')")
    return 0
