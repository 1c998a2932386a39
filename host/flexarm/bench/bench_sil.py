"""SIL speed: lockstep real-time factor (simulated s per wall s) of the default task at 1 kHz.

Runs the feed-forward lockstep run and the real-time run of `flexarm sil` on the bus this
machine has: a native vcan0/can0 when there is one, else the throwaway VM. In the VM two clocks
are reported: the guest's (instruction-counted, 1 ns per instruction, so "a 1 GIPS CPU") and
the host's wall clock (what the emulation really costs on the shared machine). Goal: >= 1 in
the VM at 1 kHz.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..sil import runner, vm

OUT = runner.ROOT / "build" / "bench-sil"
CONFIG = runner.ROOT / "host" / "configs" / "default.toml"
RUNS = ["ff", "realtime"]


def _rows(out: Path) -> list[list[str]]:
    top = json.loads((out / "report.json").read_text())
    rows = []
    for name in RUNS:
        r = json.loads((out / top["scenario_reports"][name]).read_text())
        host = r.get("host_real_time_factor")
        rows.append([name, r["timing"], r["bus"], str(r["steps"]), f"{r['real_time_factor']:.2f}",
                     f"{host:.3f}" if host is not None else "= guest", str(r["deadline_misses"]),
                     f"{1e3 * top['bus_roundtrip']['median_s']:.3f}"])
    return rows


def main() -> int:
    head = ["run", "timing", "bus", "steps", "RTF (bus clock)", "RTF (host wall)", "deadline misses",
            "round trip ms"]
    rows = []
    native = vm.native_interface()
    runner.run(CONFIG, RUNS, OUT, bus=native, echo=lambda line: None)
    rows += _rows(OUT)
    if native is None:
        rows.append(["-", "-", "native vcan: not available (no CAN in this kernel)", "-", "-", "-", "-", "-"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    for r in [head] + rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print("goal: lockstep RTF >= 1 in the VM at 1 kHz")
    return 0
