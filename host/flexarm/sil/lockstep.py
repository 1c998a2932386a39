"""The fast lockstep path: the compiled firmware core in this process against the reference plant.

The firmware core (the C of firmware/core, built with the in-process port firmware/port/lib as
`build/firmware/libflexarm-lockstep.so`, `make -C firmware lib`) is loaded with ctypes and
gets its tables from the host's encoded tables (codegen.Encoded, the bytes `flexarm tables`
writes; the core checks them like every port). The plant is SilArm, the Python reference plant
of the SIL node. Between them go the DBC's frames, built and decoded by the SIL codec (cantools):
SENSORS and SYNC per step, CONTROL for set mode, arm (the plant reset, as the harness does) and
start, COMMAND and STATUS back. No bus, no VM, no wall clock: the core's clock advances one
period per step, so a run is a pure function of the tables and the plant.

What it leaves is what a SIL run leaves: `frames.log` in candump's format (every frame, in bus
order, stamped with the step time) and `signals.csv` (report.SIGNALS), so `flexarm identify`
reads both paths' logs the same way. `tests/host/test_sil_lockstep.py` ties a run to the VM
SIL's volts for the same tables.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import codegen
from ..paths import LOCKSTEP_LIB
from . import report as rep
from .arm import SilArm, desired_tip
from .codec import Codec
from .run import AFTER_FAULT_STEPS, FAULT_NAMES, MODE_IDS, MODE_NAMES, STATE_NAMES

__all__ = [
    "LockstepUnavailable",
    "FaTable",
    "SarmCore",
    "load_library",
    "Core",
    "LockstepRun",
    "run",
    "candump_line",
    "IFACE",
]

IFACE = "vcan0"  # the interface name the logs carry, as the SIL's candump writes it


class LockstepUnavailable(RuntimeError):
    """The shared library is not built."""


class FaTable(ctypes.Structure):
    """fa_table_t of firmware/core/fa_tables.h (x86-64 layout: natural alignment, as the C)."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("schema", ctypes.c_uint16),
        ("format", ctypes.c_uint16),
        ("id", ctypes.c_uint32),
        ("rows", ctypes.c_uint32),
        ("cols", ctypes.c_uint32),
        ("period_s", ctypes.c_float),
        ("t0_s", ctypes.c_float),
        ("scale", ctypes.c_float),
        ("units", ctypes.c_char * codegen.UNITS_LEN),
        ("crc32", ctypes.c_uint32),
        ("config_hash", ctypes.c_uint8 * 8),
        ("data", ctypes.c_void_p),
    ]


_LIB: dict[str, ctypes.CDLL] = {}


def load_library(path: Path = LOCKSTEP_LIB) -> ctypes.CDLL:
    """The core's shared library (loaded once per path); LockstepUnavailable when not built."""
    key = str(path)
    if key in _LIB:
        return _LIB[key]
    if not Path(path).is_file():
        raise LockstepUnavailable(f"{path} not built (make -C firmware lib)")
    lib = ctypes.CDLL(key)
    lib.fa_lib_size.restype = ctypes.c_size_t
    lib.fa_lib_init.restype = ctypes.c_int
    lib.fa_lib_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint32]
    lib.fa_lib_reason_name.restype = ctypes.c_char_p
    lib.fa_lib_reason_name.argtypes = [ctypes.c_int]
    lib.fa_lib_frame.restype = ctypes.c_int
    lib.fa_lib_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_char_p]
    lib.fa_lib_step.restype = ctypes.c_uint32
    lib.fa_lib_step.argtypes = [ctypes.c_void_p]
    lib.fa_lib_out.restype = ctypes.c_int
    lib.fa_lib_out.argtypes = [
        ctypes.c_void_p,
        ctypes.c_uint32,
        ctypes.POINTER(ctypes.c_uint32),
        ctypes.POINTER(ctypes.c_uint8),
        ctypes.c_char_p,
    ]
    lib.fa_lib_status.restype = None
    lib.fa_lib_status.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32)]
    _LIB[key] = lib
    return lib


class Core:
    """One firmware core booted on `encs` (a complete table set, CRCs taken with the config
    hash, as commands.tables.generate returns them). `reason` is the boot check's verdict."""

    def __init__(self, encs: list[codegen.Encoded], lib: ctypes.CDLL | None = None):
        self._lib = lib or load_library()
        self._keep: list = []
        self._list = fa_tables(encs, self._keep)
        words = (int(self._lib.fa_lib_size()) + 7) // 8
        self._mem = (ctypes.c_uint64 * words)()  # 8-byte aligned, as fa_lib_t needs
        code = self._lib.fa_lib_init(self._mem, self._list, len(encs))
        self.reason = self._lib.fa_lib_reason_name(code).decode()
        self._id = ctypes.c_uint32()
        self._dlc = ctypes.c_uint8()
        self._data = ctypes.create_string_buffer(8)
        self._st = (ctypes.c_uint32 * 4)()

    def frame(self, can_id: int, data: bytes) -> bool:
        """Hand one received frame to the core; True for a fresh SYNC (a step is due)."""
        payload = bytes(data).ljust(8, b"\0")[:8]
        return bool(self._lib.fa_lib_frame(self._mem, can_id, len(data), payload))

    def step(self) -> list[tuple[int, bytes]]:
        """One control step; the frames it sent as (id, data)."""
        out = []
        for i in range(self._lib.fa_lib_step(self._mem)):
            self._lib.fa_lib_out(self._mem, i, ctypes.byref(self._id), ctypes.byref(self._dlc), self._data)
            out.append((self._id.value, self._data.raw[: self._dlc.value]))
        return out

    def status(self) -> tuple[int, int, int, int]:
        """(state, mode, fault, run step) of the core."""
        self._lib.fa_lib_status(self._mem, self._st)
        return self._st[0], self._st[1], self._st[2], self._st[3]


def fa_tables(encs: list[codegen.Encoded], keep: list):
    """The fa_table_t list of `encs` (their C arrays appended to `keep`)."""
    tables = (FaTable * len(encs))()
    for t, e in zip(tables, encs):
        raw = np.ascontiguousarray(e.raw)
        ctype = ctypes.c_float if e.format == codegen.FORMAT_F32 else ctypes.c_int16
        buf = (ctype * raw.size).from_buffer_copy(raw.tobytes())
        keep.append(buf)
        t.magic, t.schema, t.format, t.id = codegen.MAGIC, codegen.SCHEMA, e.format, e.id
        t.rows, t.cols = e.rows, e.cols
        t.period_s, t.t0_s, t.scale = e.table.period_s, e.table.t0_s, e.scale
        t.units = codegen.units_field(e.table).encode()  # as the CRC took it
        t.crc32 = e.crc32
        t.config_hash[:] = list(bytes.fromhex(e.config_hash[:16]))
        t.data = ctypes.cast(buf, ctypes.c_void_p)
    keep.append(tables)
    return (ctypes.c_void_p * len(encs))(*[ctypes.addressof(t) for t in tables])


class SarmCore:
    """The serial-arm controller (core/sarm.c, port/lib/sarm_lockstep.c) booted in lockstep on
    `encs` (a joint set), streaming JOINT_NOMINAL when `nominal`. `reason`: the check's verdict
    ("none" when the set passed)."""

    def __init__(self, encs: list[codegen.Encoded], nominal: bool = False, lib: ctypes.CDLL | None = None):
        lib = lib or load_library()
        if not hasattr(lib, "fa_sarm_lib_size"):
            raise LockstepUnavailable("the lockstep library has no serial-arm port: rebuild it (make -C firmware lib)")
        lib.fa_sarm_lib_size.restype = ctypes.c_size_t
        lib.fa_sarm_lib_init.restype = ctypes.c_int
        lib.fa_sarm_lib_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int]
        lib.fa_sarm_lib_reason_name.restype = ctypes.c_char_p
        lib.fa_sarm_lib_reason_name.argtypes = [ctypes.c_int]
        lib.fa_sarm_lib_frame.restype = ctypes.c_int
        lib.fa_sarm_lib_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_char_p]
        lib.fa_sarm_lib_step.restype = ctypes.c_uint32
        lib.fa_sarm_lib_step.argtypes = [ctypes.c_void_p]
        lib.fa_sarm_lib_out.restype = ctypes.c_int
        lib.fa_sarm_lib_out.argtypes = [
            ctypes.c_void_p,
            ctypes.c_uint32,
            ctypes.POINTER(ctypes.c_uint32),
            ctypes.POINTER(ctypes.c_uint8),
            ctypes.c_char_p,
        ]
        lib.fa_sarm_lib_dropped.restype = ctypes.c_uint32
        lib.fa_sarm_lib_dropped.argtypes = [ctypes.c_void_p]
        self._lib = lib
        self._keep: list = []
        self._list = fa_tables(encs, self._keep)
        words = (int(lib.fa_sarm_lib_size()) + 7) // 8
        self._mem = (ctypes.c_uint64 * words)()
        code = lib.fa_sarm_lib_init(self._mem, self._list, len(encs), int(bool(nominal)))
        self.reason = "none" if code == 0 else lib.fa_sarm_lib_reason_name(code).decode()
        self._id = ctypes.c_uint32()
        self._dlc = ctypes.c_uint8()
        self._data = ctypes.create_string_buffer(8)

    def _outputs(self, n: int) -> list[tuple[int, bytes]]:
        out = []
        for i in range(n):
            self._lib.fa_sarm_lib_out(self._mem, i, ctypes.byref(self._id), ctypes.byref(self._dlc), self._data)
            out.append((self._id.value, self._data.raw[: self._dlc.value]))
        return out

    def frame(self, can_id: int, data: bytes) -> tuple[bool, list[tuple[int, bytes]]]:
        """One received frame: (a fresh SYNC, the frames the controller sent in answer)."""
        payload = bytes(data).ljust(8, b"\0")[:8]
        fresh = bool(self._lib.fa_sarm_lib_frame(self._mem, can_id, len(data), payload))
        return fresh, self._outputs(self._nout())

    def _nout(self) -> int:
        """Frames the last call sent (fa_sarm_lib_out answers 0 for each of them)."""
        n = 0
        while self._lib.fa_sarm_lib_out(self._mem, n, ctypes.byref(self._id), ctypes.byref(self._dlc), self._data) == 0:
            n += 1
        return n

    def step(self) -> list[tuple[int, bytes]]:
        """One step; the frames it sent as (id, data)."""
        return self._outputs(int(self._lib.fa_sarm_lib_step(self._mem)))

    def dropped(self) -> int:
        return int(self._lib.fa_sarm_lib_dropped(self._mem))


def candump_line(t: float, can_id: int, data: bytes, iface: str = IFACE) -> str:
    """One frame as `candump -L` writes it: (seconds) iface ID#DATA."""
    return f"({t:.6f}) {iface} {can_id:03X}#{bytes(data).hex().upper()}"


@dataclass
class LockstepRun:
    """What one run leaves: its signals (running steps), every frame, the fault if any."""

    signals: rep.Signals
    frames: list[tuple[float, int, bytes]] = field(default_factory=list)
    fault: str | None = None
    fault_step: int | None = None
    final_state: str = ""
    steps: int = 0

    def frames_log(self) -> str:
        return "".join(candump_line(t, i, d) + "\n" for t, i, d in self.frames)

    def write(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "frames.log").write_text(self.frames_log())
        (out / "signals.csv").write_text(self.signals.to_csv())


def run(
    encs: list[codegen.Encoded],
    cfg,
    mode: str,
    steps: int,
    plant: SilArm | None = None,
    tip_loads: bool | None = None,
    core: Core | None = None,
) -> LockstepRun:
    """Boot a core on `encs`, hand it through set mode `mode` (ff, loop, both, ident), arm and
    start as the SIL harness does, and run `steps` steps from the start (or to a fault and
    AFTER_FAULT_STEPS more) against `plant` (default: SilArm of `cfg`; a truth arm when cfg is
    one). tip_loads: the task's tip force and moment on the plant (default: yes, but not in
    IDENT: the identification runs with the tip free).

    The sequence is the harness's (harness._handshake, _run_lockstep): still steps (sensors and
    SYNC, the plant does not move) until idle; SET_MODE; the plant reset and one still step;
    ARM; START, whose first running step is run step 0, then one plant step per SYNC. Each step
    sends the CONTROL request first, then SENSORS, then SYNC."""
    core = core or Core(encs)
    if core.reason != "none":
        raise ValueError(f"the firmware refused the tables: {core.reason}")
    plant = plant or SilArm(cfg)
    loads = (mode != "ident") if tip_loads is None else tip_loads
    T = float(cfg.loop.sample_period)
    codec = Codec(plant.strain_per_unit)
    by_name = {e.table.name: e.table.data for e in encs}
    y_ref = by_name["y_ref"][:, 0] + by_name["correction"][:, 0]
    log: list[tuple[float, int, bytes]] = []
    counters = {"sensor": 0, "sync": 0, "control": 0, "k": 0}
    volts = 0.0

    def send(msg) -> bool:
        log.append((counters["k"] * T, msg.arbitration_id, bytes(msg.data)))
        return core.frame(msg.arbitration_id, bytes(msg.data))

    def bus_step(request: str | None = None, advance: bool = False):
        """One step on the bus: request, SENSORS, SYNC, the firmware's answer; the plant
        moves under the command only when `advance`. Returns the reading and the STATUS."""
        nonlocal volts
        if request is not None:
            counters["control"] += 1
            send(
                codec.control(request, MODE_NAMES[mode] if request == "SET_MODE" else "UNCHANGED", counters["control"])
            )
        reading = plant.sensors()
        counters["sensor"] += 1
        send(codec.sensors(reading, counters["sensor"]))
        counters["sync"] += 1
        status = None
        if send(codec.sync(counters["sync"])):
            for can_id, data in core.step():
                log.append((counters["k"] * T, can_id, data))
                name, values = codec.decode_frame(can_id, data)
                if values is None:
                    continue
                if name == "COMMAND":
                    volts = float(values["armature_voltage"])
                elif name == "STATUS":
                    status = values
        if advance:
            plant.step(volts)
        counters["k"] += 1
        return reading, status

    def state_of(status) -> str | None:
        return STATE_NAMES.get(int(status["state"])) if status is not None else None

    bus_step()  # boot -> idle (the core boots at once)
    _, st = bus_step("SET_MODE")
    if st is None or int(st["mode"]) != MODE_IDS[mode]:
        raise RuntimeError(f"lockstep: the firmware did not take mode {mode}")
    plant.reset()  # the plant and its noise start here, as in the SIL
    if not loads:
        plant.clear_loads()
    bus_step()
    _, st = bus_step("ARM")
    if state_of(st) != "ARMED":
        raise RuntimeError(f"lockstep: ARM left the firmware in {state_of(st)}")
    rows: list[tuple] = []
    fault: str | None = None
    fault_step: int | None = None
    nan = float("nan")
    request: str | None = "START"
    k = 0
    while True:
        truth = (plant.tip(), plant.point(plant.lam), plant.base())
        reading, st = bus_step(request, advance=True)
        request = None
        if state_of(st) not in ("RUNNING", "DONE", "FAULT"):
            raise RuntimeError(f"lockstep: START left the firmware in {state_of(st)}")
        rows.append(
            (
                k * T,
                nan,
                truth[0],
                float(y_ref[min(k, len(y_ref) - 1)]) if mode != "ident" else nan,
                truth[1],
                nan,
                volts,
                truth[2],
                reading["encoder_counts"],
                reading["root_strain"],
                reading["tip_force"],
                reading["tip_moment"],
                float(st["state"]),
                float(st["mode"]),
            )
        )
        if fault is None and state_of(st) == "FAULT":
            fault = FAULT_NAMES.get(int(st["fault"])) or f"code {int(st['fault'])}"
            fault_step = k
        if (fault_step is None and k >= steps - 1) or (fault_step is not None and k - fault_step >= AFTER_FAULT_STEPS):
            break
        k += 1
    sig = rep.Signals.from_rows(rows)
    if mode != "ident" and len(sig):
        sig.columns["tip_desired"] = desired_tip(cfg, sig["t"])
    state = STATE_NAMES.get(core.status()[0], "?")
    return LockstepRun(sig, log, fault, fault_step, state, len(rows))
