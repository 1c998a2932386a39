"""Read the IDENT run out of a log: a candump file (the SIL's frames.log, or a rig's) or a SIL
signals.csv, into one sample per control step, and refuse what cannot be identified from.

Candump (`(seconds) iface ID#DATA`, one frame a line): every frame is decoded with the DBC
(cantools). A COMMAND frame carries the volts of its step, the firmware's step counter and the
sequence number of the SENSORS frame that step used; the STATUS frame after it the state and
the mode. So each step pairs the reading taken at its start (encoder counts, root strain raw)
with the volts held over it, whatever the frames' timing. The HEARTBEAT carries the first two
bytes of the tables' config hash, which must be the design config's.

signals.csv (`flexarm sil`'s, or the fast lockstep path's): one row per running step with the
volts, the encoder counts, the strain, the firmware's state and mode.

The IDENT segment starts at the first step whose STATUS says RUNNING in mode IDENT (run step
0) and runs to the end of the schedule (excitation.schedule). A log that cannot serve is a
LogError with one line naming the problem: no IDENT segment, too short for the lowest band,
clipped voltage, dropped frames, tables of another config, a line that is not a frame.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import protocol
from ..inversion.firmware import encoder_m_per_count
from . import excitation

__all__ = ["LogError", "Samples", "read", "read_candump", "read_signals", "segment"]


class LogError(ValueError):
    """A log the identification cannot use (the message names the problem)."""


@dataclass
class Samples:
    """One entry per control step from the start request on (run step k = index)."""

    volts: np.ndarray  # V held over the step
    encoder_m: np.ndarray  # carriage travel of the step's reading, m
    strain: np.ndarray  # root strain of the step's reading, -
    state: np.ndarray  # firmware state code (STATUS)
    source: str  # "candump" or "signals.csv"
    period_s: float
    config_hash16: int | None = None  # hb_config_hash of the log (candump)

    def __len__(self) -> int:
        return int(self.volts.size)


_LINE = re.compile(r"^\s*\(([0-9.]+)\)\s+(\S+)\s+([0-9A-Fa-f]{1,8})#([0-9A-Fa-f]*)\s*$")


def _code(message: str, signal: str, name: str) -> int:
    return protocol.code(message, signal, name)


def read_candump(path: Path, cfg) -> Samples:
    """Every step of the log as (volts, encoder, strain, state, mode), then the IDENT segment."""
    db = protocol.load_database()
    by_id = {m.frame_id: m for m in db.messages}
    ids = {name: protocol.frame_id(name) for name in ("SENSORS", "COMMAND", "STATUS", "HEARTBEAT")}
    sensors: dict[int, dict] = {}  # sensor_seq -> SENSORS seen since the last COMMAND
    steps: list[list] = []  # [command_step, volts, seq_used, state, mode]
    hb_hash = None
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None:
            raise LogError(f"{path}:{lineno}: not a candump frame line ('(seconds) iface ID#DATA')")
        can_id, data = int(m.group(3), 16), bytes.fromhex(m.group(4)) if len(m.group(4)) % 2 == 0 else None
        if data is None:
            raise LogError(f"{path}:{lineno}: odd number of data digits")
        spec = by_id.get(can_id)
        if spec is None or len(data) != spec.length:
            continue  # frames the DBC rejects (garbage on the bus) carry nothing for us
        values: dict[str, Any] = dict(spec.decode(data, decode_choices=False))  # type: ignore[arg-type]
        if can_id == ids["SENSORS"]:
            sensors[int(values["sensor_seq"])] = values
        elif can_id == ids["COMMAND"]:
            # the reading of this step: a SENSORS frame since the previous COMMAND (a sequence
            # number 256 steps old is not it)
            reading = sensors.get(int(values["sensor_seq_used"]))
            sensors = {}
            steps.append(
                [
                    int(values["command_step"]),
                    float(values["armature_voltage"]),
                    int(values["sensor_seq_used"]),
                    reading,
                    None,
                    None,
                ]
            )
        elif can_id == ids["STATUS"] and steps and steps[-1][4] is None:
            steps[-1][4] = int(values["state"])
            steps[-1][5] = int(values["mode"])
        elif can_id == ids["HEARTBEAT"]:
            hb_hash = int(values["hb_config_hash"])
    if not steps:
        raise LogError(f"{path}: no COMMAND frames: not a log of a flexarm run")
    running, ident = _code("STATUS", "state", "RUNNING"), _code("STATUS", "mode", "IDENT")
    first = next((i for i, s in enumerate(steps) if s[4] == running and s[5] == ident), None)
    if first is None:
        raise LogError(f"{path}: no IDENT segment (no step running in mode IDENT)")
    seg = steps[first:]
    # the segment lasts while the firmware stays in IDENT, running or done
    done = _code("STATUS", "state", "DONE")
    end = next((i for i, s in enumerate(seg) if s[5] != ident or s[4] not in (running, done)), len(seg))
    seg = seg[:end]
    cmd_steps = np.array([s[0] for s in seg], dtype=np.int64)
    gaps = np.diff(cmd_steps)
    if np.any(gaps != 1):
        at = int(np.argmax(gaps != 1))
        missing = int(np.sum(np.where(gaps > 1, gaps - 1, 0)))
        raise LogError(
            f"{path}: dropped frames: {missing} COMMAND frames missing in the IDENT segment (first after run step {at})"
        )
    seqs = np.array([s[2] for s in seg], dtype=np.int64)
    repeat = np.nonzero((np.diff(seqs) % 256) != 1)[0]
    lost = [i for i, s in enumerate(seg) if s[3] is None]
    if repeat.size or lost:
        at = int(repeat[0] + 1) if repeat.size else lost[0]
        raise LogError(
            f"{path}: dropped frames: SENSORS frames missing in the IDENT segment "
            f"({max(int(repeat.size), len(lost))} steps without a fresh reading, first at run step {at})"
        )
    counts = np.array([s[3]["encoder_counts"] for s in seg], dtype=float)
    strain_raw = np.array([s[3]["root_strain_raw"] for s in seg], dtype=float)
    return Samples(
        volts=np.array([s[1] for s in seg]),
        encoder_m=counts * encoder_m_per_count(cfg),
        strain=strain_raw * float(cfg.loop.strain_per_count),
        state=np.array([s[4] for s in seg], dtype=int),
        source="candump",
        period_s=float(cfg.loop.sample_period),
        config_hash16=hb_hash,
    )


def read_signals(path: Path, cfg) -> Samples:
    """The IDENT segment of a SIL signals.csv (report.SIGNALS columns, one row per running step)."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not rows:
        raise LogError(f"{path}: empty")
    head = [h.split(" [")[0] for h in rows[0]]
    need = ("t", "volts", "encoder", "strain", "state", "mode")
    missing = [n for n in need if n not in head]
    if missing:
        raise LogError(f"{path}: not a flexarm signals.csv (no column {', '.join(missing)})")
    col = {n: head.index(n) for n in need}
    try:
        # an empty cell: no value at that step (report.Signals.to_csv)
        data = np.array([[float(r[col[n]] or "nan") for n in need] for r in rows[1:] if r], dtype=float)
    except (ValueError, IndexError):
        raise LogError(f"{path}: a row is not numeric or is short") from None
    if data.size == 0:
        raise LogError(f"{path}: no IDENT segment (no rows)")
    t, volts, enc, strain, state, mode = data.T
    running, done = _code("STATUS", "state", "RUNNING"), _code("STATUS", "state", "DONE")
    ident = _code("STATUS", "mode", "IDENT")
    inside = (mode == ident) & ((state == running) | (state == done))
    if not inside.any():
        raise LogError(f"{path}: no IDENT segment (no step running in mode IDENT)")
    first = int(np.argmax(inside))
    stop = first + int(np.argmin(inside[first:])) if not inside[first:].all() else len(inside)
    T = float(cfg.loop.sample_period)
    t, volts, enc, strain, state = (
        t[first:stop],
        volts[first:stop],
        enc[first:stop],
        strain[first:stop],
        state[first:stop],
    )
    steps = np.rint((t - t[0]) / T)
    if np.any(np.diff(steps) != 1) or np.any(np.abs(t - t[0] - steps * T) > 0.25 * T):
        raise LogError(f"{path}: dropped frames: the IDENT segment's rows are not one per loop period")
    bad = ~np.isfinite(enc) | ~np.isfinite(strain) | ~np.isfinite(volts)
    if bad.any():
        raise LogError(
            f"{path}: dropped frames: {int(bad.sum())} steps without a sensor reading "
            f"(first at run step {int(np.argmax(bad))})"
        )
    return Samples(volts, enc * encoder_m_per_count(cfg), strain, state.astype(int), "signals.csv", T)


def read(path: str | Path, cfg) -> Samples:
    """A candump log or a signals.csv (by content: a CSV header line, or candump lines)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    with open(path, "rb") as fh:
        start = fh.read(256)
    looks_csv = start.lstrip().startswith(b"t [") or start.lstrip().startswith(b"t,")
    s = read_signals(path, cfg) if looks_csv else read_candump(path, cfg)
    check(s, cfg, path)
    return s


def check(s: Samples, cfg, path: Path) -> None:
    """The config's tables, the length the lowest band needs, no clipped volts."""
    if s.config_hash16 is not None:
        want = int.from_bytes(bytes.fromhex(cfg.hash[:4]), "little")
        if s.config_hash16 != want:
            raise LogError(
                f"{path}: the run's tables are of another config (heartbeat hash {s.config_hash16:04x}, "
                f"--config has {want:04x})"
            )
    sched = excitation.schedule(cfg)
    first, last = sched.measured()
    if len(s) < last:
        have = max(0.0, (len(s) - first) / sched.rows)
        raise LogError(
            f"{path}: too short for the lowest band: {have:.2f} measured periods of "
            f"{sched.rows * sched.dt:g} s after the {sched.settle_periods} settling, the {sched.periods} of "
            f"[ident] needed (the lowest line, {excitation.settings(cfg)['f_min']:g} Hz, needs whole periods)"
        )
    supply = float(cfg.motor.supply_voltage)
    lsb = protocol.resolution("COMMAND", "armature_voltage")
    clipped = np.abs(s.volts[:last]) >= supply - 0.5 * lsb
    if clipped.any():
        raise LogError(
            f"{path}: clipped voltage: {int(clipped.sum())} steps of the excitation at the supply "
            f"(+/- {supply:g} V, first at run step {int(np.argmax(clipped))}): lower [ident] amplitude"
        )
    if not math.isfinite(float(np.sum(s.volts))):
        raise LogError(f"{path}: non-finite volts")


def segment(s: Samples, start: int, stop: int) -> Samples:
    """Run steps [start, stop) of the samples."""
    return Samples(
        s.volts[start:stop],
        s.encoder_m[start:stop],
        s.strain[start:stop],
        s.state[start:stop],
        s.source,
        s.period_s,
        s.config_hash16,
    )
