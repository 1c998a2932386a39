"""Benchmark of the firmware core on x86-64.

- Instructions per control step: valgrind --tool=callgrind, counting only fa_on_frame (the
  SENSORS frame) and fa_step (observer, law, drive, COMMAND/STATUS out), on the test table set
  with N = 2 modes in LOOP mode and in IDENT mode (`make -C firmware callgrind`). Goal <= 2,000.
- Steps per second in lockstep with the in-process loopback double (no CAN): the Linux binary
  `flexarm-linux --loopback --lockstep`, SENSORS + SYNC in, COMMAND + STATUS out per step.
  Goal >= 100,000.
- Clock mode, informational: wall time of 2000 steps at 1 kHz on clock_nanosleep(TIMER_ABSTIME)
  and the steps that ended more than a period after their release (this shared machine's load).
"""

from __future__ import annotations

import re
import subprocess

from ..paths import FIRMWARE, FIRMWARE_BUILD, FIRMWARE_LINUX

BUILD = FIRMWARE_BUILD
LINUX_BIN = FIRMWARE_LINUX
INSTR_GOAL = 2000
RATE_GOAL = 100_000
LOCKSTEP_STEPS = 300_000


def _make(*targets: str) -> str:
    out = subprocess.run(
        ["make", "--no-print-directory", "-C", str(FIRMWARE), f"BUILD={BUILD}", *targets],
        check=True,
        capture_output=True,
        text=True,
    )
    return out.stdout


def _find(pattern: str, text: str) -> re.Match[str]:
    """The first match of `pattern` in a tool's output; RuntimeError naming it when there is none."""
    m = re.search(pattern, text)
    if m is None:
        raise RuntimeError(f"no {pattern!r} in the output:\n{text[-2000:]}")
    return m


def _lockstep_rate(tables: str) -> tuple[float, str]:
    out = subprocess.run(
        [
            str(LINUX_BIN),
            "--loopback",
            "--lockstep",
            "--mode",
            "loop",
            "--tables",
            tables,
            "--steps",
            str(LOCKSTEP_STEPS),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rate = float(_find(r"steps_per_s=(\d+)", out).group(1))
    state = _find(r"state=(\w+) fault=(\w+)", out).group(0)
    return rate, state


def main() -> int:
    text = _make("callgrind")
    rows = []
    for law in ("loop", "ident"):
        m = _find(rf"callgrind: steps=(\d+) modes=(\d+) law={law} instructions=(\d+) per_step=(\d+)", text)
        per_step = int(m.group(4))
        rows.append(
            (
                f"instructions per step (callgrind, N=2, {law})",
                f"{per_step:d}",
                f"<= {INSTR_GOAL}",
                per_step <= INSTR_GOAL,
            )
        )
    _make("linux")
    tables = ["fixture"]
    probe = subprocess.run(
        [str(LINUX_BIN), "--loopback", "--lockstep", "--tables", "host", "--steps", "1"], capture_output=True, text=True
    )
    if probe.returncode == 0:
        tables.append("host")
    for t in tables:
        rate, state = _lockstep_rate(t)
        rows.append((f"lockstep steps/s, loopback, {t} tables", f"{rate:,.0f}", f">= {RATE_GOAL:,}", rate >= RATE_GOAL))
        rows.append((f"  ... final {state}", "", "", True))
    # Clock mode (informational): 2000 steps at the tables' 1 kHz, late steps counted only.
    out = subprocess.run(
        [
            str(LINUX_BIN),
            "--loopback",
            "--mode",
            "loop",
            "--tables",
            "fixture",
            "--steps",
            "2000",
            "--deadline-misses",
            "0",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    wall = float(_find(r"wall_s=([0-9.]+)", out).group(1))
    misses = int(_find(r"deadline_misses=(\d+)", out).group(1))
    rows.append(("clock mode, 2000 steps at 1 kHz: wall s", f"{wall:.3f}", "", True))
    rows.append(("  ... steps ending > 1 period after release", f"{misses:d}", "", True))
    print(f"{'what':<44} {'value':>12} {'goal':>10}  ok")
    for what, value, goal, ok in rows:
        print(f"{what:<44} {value:>12} {goal:>10}  {'' if not goal else ('yes' if ok else 'MISSED')}")
    return 0 if all(ok for *_, ok in rows) else 1
