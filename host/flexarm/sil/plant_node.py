"""The plant as a CAN node: a plant stepping object behind the DBC frames.

The plant object (`flexarm.plant` through `sil.plant_adapter`, or a test double) offers
`sensors()` (a reading at the present state, noise drawn from its seeded generator),
`step(volts)` (one control period, zero-order hold) and the true positions `tip()`, `base()`,
`point(lam)` for the report.

Lockstep (deterministic): per control step the node sends SENSORS, then SYNC; the firmware runs
exactly one step and answers COMMAND and STATUS; the node applies the commanded volts over one
period and moves on. A command that does not come within `command_timeout_s` of wall time is
counted as missing and the previous volts are held, as a real drive would.

Real time: the node ticks on the wall clock (absolute deadlines on the monotonic clock), applies
the newest COMMAND that has arrived, steps, and sends SENSORS (late by the plant's seeded
frame jitter, `frame_delay`, when the rig has one). Ticks that start more than one period after
their release are the node's own deadline misses; ticks in which no new command arrived are
late commands.

Fault injection for the acceptance scenarios lives here too (`Faults`): drop a fraction of the
SENSORS frames, stop the plant at a given step (no sensors, no stepping; in lockstep SYNC goes
on as the bus clock), inject garbage frames (unknown ids and known ids with a wrong DLC) from a
separate socket, so that firmware and plant node both have to reject them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import can
import numpy as np

from . import bus as sbus
from .codec import Codec

__all__ = ["Faults", "Counters", "StepRecord", "FirmwareStatus", "PlantNode", "open_node"]


@dataclass(frozen=True)
class Faults:
    """What goes wrong on purpose in a run; the default is a clean run."""

    drop_sensor_fraction: float = 0.0  # SENSORS frames not sent (per step, random)
    stop_at_step: int | None = None  # the plant goes silent from this running step on
    garbage_per_step: float = 0.0  # mean garbage frames injected per step (Poisson)
    sync_stop_at_step: int | None = None  # lockstep: no SYNC from this running step on until
    # the firmware reports a fault (sensors go on)
    seed: int = 0


@dataclass
class Counters:
    steps: int = 0
    commands_missing: int = 0  # lockstep: no COMMAND within the timeout
    sync_silence_s: float | None = None  # sync_stop_at_step: last SYNC to the fault's STATUS
    commands_late: int = 0  # real time: no new COMMAND since the previous tick
    commands_lost: int = 0  # gaps in command_seq
    status_missing: int = 0  # lockstep: no STATUS within the timeout
    node_deadline_misses: int = 0  # real time: the node's own late ticks
    sensors_dropped: int = 0
    garbage_sent: int = 0
    garbage_seen: int = 0  # invalid frames the node itself received and rejected


@dataclass
class StepRecord:
    """One control step as the plant saw it: state before the step and what it was told."""

    k: int
    truth: dict  # tip, base, y (m) before the step
    sensors: dict | None  # what was read (None: plant stopped)
    sent: bool  # the SENSORS frame went out
    volts: float  # applied over the step
    command: dict | None  # this step's COMMAND (None: missing or late)
    status: dict | None  # newest STATUS


@dataclass
class FirmwareStatus:
    """Newest STATUS, with the DBC's modulo counters unwrapped to running totals."""

    last: dict | None = None
    first: dict | None = None
    totals: dict = field(default_factory=lambda: {k: 0 for k in Codec.STATUS_COUNTERS})
    deadline_misses: int = 0
    frames: int = 0

    def update(self, st: dict) -> None:
        if self.last is not None:
            for k, mod in Codec.STATUS_COUNTERS.items():
                self.totals[k] += (int(st[k]) - int(self.last[k])) % mod
        else:
            self.first = st
            for k in Codec.STATUS_COUNTERS:
                self.totals[k] = int(st[k])
        self.deadline_misses = int(st["deadline_misses"])  # saturating, not modulo
        self.last = st
        self.frames += 1


class PlantNode:
    """The HOST node of the DBC around a plant stepping object."""

    def __init__(
        self,
        bus: can.BusABC,
        plant,
        codec: Codec,
        period_s: float,
        lam: float,
        faults: Faults = Faults(),
        command_timeout_s: float = 0.5,
        injector: can.BusABC | None = None,
    ):
        self.bus, self.plant, self.codec = bus, plant, codec
        self.period = float(period_s)
        self.lam = float(lam)
        self.faults = faults
        self.timeout = float(command_timeout_s)
        self.injector = injector
        self.rng = np.random.default_rng(faults.seed)
        self.counters = Counters()
        self.status = FirmwareStatus()
        self.heartbeat: dict | None = None
        self.sync_step = 0
        self.first_status_t: float | None = None  # time.monotonic() of the firmware's first STATUS
        self.sensor_seq = 0
        self.control_seq = 0
        self.volts = 0.0
        self.last_command: dict | None = None
        self._cmd_seq: int | None = None
        self._last_sync_t: float | None = None  # sync_stop_at_step: SYNC times
        self._sync_t: float | None = None

    # -- frames out ---------------------------------------------------------------------------
    def send_sensors(self, reading: dict | None) -> bool:
        """Send one SENSORS frame (None: dropped, the sequence still advances). True if sent."""
        self.sensor_seq = (self.sensor_seq + 1) % 256
        if reading is None:
            self.counters.sensors_dropped += 1
            return False
        self.bus.send(self.codec.sensors(reading, self.sensor_seq))
        return True

    def send_sync(self) -> None:
        self.sync_step += 1
        self.bus.send(self.codec.sync(self.sync_step))

    def send_control(self, request: str, mode: str = "UNCHANGED") -> None:
        self.control_seq = (self.control_seq + 1) % 256
        self.bus.send(self.codec.control(request, mode, self.control_seq))

    def inject_garbage(self) -> None:
        """Random frames the DBC does not allow: unknown ids, or known ids with a wrong DLC."""
        if not self.faults.garbage_per_step:
            return
        out = self.injector or self.bus
        for _ in range(self.rng.poisson(self.faults.garbage_per_step)):
            out.send(self.codec.garbage(self.rng))
            self.counters.garbage_sent += 1

    # -- frames in ----------------------------------------------------------------------------
    def _take(self, msg: can.Message) -> str | None:
        """Decode one received frame into the node's state; its kind, or None when rejected."""
        kind, sig = self.codec.decode(msg)
        if kind is None:
            self.counters.garbage_seen += 1
        elif kind == "COMMAND":
            assert sig is not None
            seq = int(sig["command_seq"])
            if self._cmd_seq is not None:
                self.counters.commands_lost += (seq - self._cmd_seq - 1) % 256
            self._cmd_seq = seq
            self.last_command = sig
        elif kind == "STATUS":
            if self.first_status_t is None:
                self.first_status_t = time.monotonic()
            assert sig is not None
            self.status.update(sig)
        elif kind == "HEARTBEAT":
            self.heartbeat = sig
        return kind

    def drain(self, max_frames: int = 64) -> list[str | None]:
        """Read what is already queued, without waiting, at most `max_frames` (a node slower
        than the firmware's frame rate must still get back to its clock); the kinds read."""
        kinds: list[str | None] = []
        while len(kinds) < max_frames and (msg := self.bus.recv(timeout=0.0)) is not None:
            kinds.append(self._take(msg))
        return kinds

    def wait_reply(self, count: bool = True) -> tuple[dict | None, dict | None]:
        """Lockstep: wait for this step's COMMAND and STATUS (or the timeout); `count` the
        missing ones (not in the hand-shake, where the firmware may still be starting)."""
        command = status = None
        deadline = time.monotonic() + self.timeout
        while command is None or status is None:
            left = deadline - time.monotonic()
            msg = self.bus.recv(timeout=left) if left > 0 else None
            if msg is None:
                break
            kind = self._take(msg)
            if kind == "COMMAND":
                command = self.last_command
            elif kind == "STATUS":
                status = self.status.last
        if command is None and count:
            self.counters.commands_missing += 1
        if status is None and count:
            self.counters.status_missing += 1
        return command, status

    # -- stepping -----------------------------------------------------------------------------
    def truth(self) -> dict:
        p = self.plant
        return {"tip": p.tip(), "base": p.base(), "y": p.point(self.lam)}

    def lockstep(self, k: int, drop: bool = False, advance: bool = True) -> StepRecord:
        """One lockstep control step. advance=False keeps the plant still (hand-shake steps);
        a stopped plant (faults.stop_at_step) sends no sensors and does not move."""
        stopped = self.faults.stop_at_step is not None and k >= self.faults.stop_at_step and advance
        silent = (
            self.faults.sync_stop_at_step is not None
            and k >= self.faults.sync_stop_at_step
            and advance
            and not (self.status.last and int(self.status.last["fault"]))
        )
        truth = self.truth()
        reading = None if stopped else self.plant.sensors()
        sent = False if stopped else self.send_sensors(None if drop else reading)
        if advance:  # garbage only while the task runs (counted per run)
            self.inject_garbage()
        if silent:  # no SYNC: only the firmware's watchdog can answer
            if self._sync_t is None:
                self._sync_t = self._last_sync_t
        else:
            self.send_sync()
            self._last_sync_t = time.monotonic()
        command, status = self.wait_reply(count=advance and not silent)
        if (
            silent
            and status is not None
            and int(status["fault"])
            and self.counters.sync_silence_s is None
            and self._sync_t is not None
        ):
            self.counters.sync_silence_s = time.monotonic() - self._sync_t
        if command is not None:
            self.volts = float(command["armature_voltage"])
        if advance and not stopped:
            self.plant.step(self.volts)
        self.counters.steps += 1
        return StepRecord(k, truth, reading, sent, self.volts, command, status)

    def realtime(self, steps: int, on_step, drop=None) -> None:
        """`steps` ticks on the wall clock; `on_step(record) -> bool` after each, True stops."""
        release0 = time.monotonic()
        seen = None
        for k in range(steps):
            release = release0 + k * self.period
            now = time.monotonic()
            if now < release:
                time.sleep(release - now)
            elif now - release > self.period:
                self.counters.node_deadline_misses += 1
            self.drain()
            cmd = self.last_command
            fresh = cmd is not None and cmd["command_seq"] != seen
            if cmd is not None and fresh:
                seen = cmd["command_seq"]
                self.volts = float(cmd["armature_voltage"])
            elif k > 0:
                self.counters.commands_late += 1
            stopped = self.faults.stop_at_step is not None and k >= self.faults.stop_at_step
            truth = self.truth()
            reading, sent = None, False
            if not stopped:
                self.plant.step(self.volts)
                reading = self.plant.sensors()
                dropped = bool(drop[k]) if drop is not None and k < len(drop) else False
                delay = self._frame_delay()
                if delay > 0:  # the rig's frame timing jitter: this SENSORS frame leaves late
                    time.sleep(delay)
                sent = self.send_sensors(None if dropped else reading)
                self.inject_garbage()
            self.counters.steps += 1
            if on_step(StepRecord(k, truth, reading, sent, self.volts, cmd if fresh else None, self.status.last)):
                break

    def _frame_delay(self) -> float:
        """How late this tick's SENSORS frame leaves (s): the plant's seeded jitter, if it has one."""
        delay = getattr(self.plant, "frame_delay", None)
        return float(delay()) if delay is not None else 0.0

    def close(self):
        for b in (self.bus, self.injector):
            if b is not None:
                b.shutdown()


def open_node(
    iface: str,
    plant,
    codec: Codec,
    period_s: float,
    lam: float,
    faults: Faults = Faults(),
    command_timeout_s: float = 0.5,
) -> PlantNode:
    """A plant node on `iface`, with its own socket for garbage injection when asked for."""
    injector = sbus.open_bus(iface) if faults.garbage_per_step else None
    return PlantNode(sbus.open_bus(iface), plant, codec, period_s, lam, faults, command_timeout_s, injector)
