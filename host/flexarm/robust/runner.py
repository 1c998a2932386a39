"""One sample of the campaign: the compiled firmware core against the C plant stepper, in process.

`build/firmware/libflexarm-robust.so` (`make -C firmware robust-lib`) links the C of
firmware/core as it is with firmware/sil/plant_step.c and the DBC's generated codec; its
`fa_lockstep_run` (firmware/sil/lockstep_run.h) runs the SIL's hand-shake and one lockstep per
control step, frames in and out, in one call. The law that runs is the firmware's, never a
Python copy of it. The plant is the truth arm's: `rig.RigStepper.plan` through
`sil.fast_node.write_plan`, exactly what the SIL's C plant node executes.

The tables are the design's (`commands.tables.generate`, the bytes `flexarm tables` writes),
encoded once per process (`TableSet`). The error measure is the SIL checks': RMS and largest
tip error against the task's desired tip path over the logged run steps, and the peak command
(`sil.report.error_metrics`).
"""

from __future__ import annotations

import ctypes
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import codegen
from ..paths import FIRMWARE_BUILD
from ..sil import fast_node, lockstep
from ..sil import report as rep
from ..sil.arm import SilArm, desired_tip
from ..sil.run import AFTER_FAULT_STEPS, FAULT_NAMES, MODE_IDS
from ..timegrid import steps as grid_steps

__all__ = ["LIBRARY", "RunnerUnavailable", "TableSet", "ArmRun", "load_library", "plan_bytes", "run_arm", "CODES"]

LIBRARY = FIRMWARE_BUILD / "libflexarm-robust.so"

CODES = {
    0: "ok",
    1: "the firmware refused the tables",
    2: "not a plan",
    3: "the firmware did not take the mode",
    4: "ARM did not leave the firmware armed",
    5: "START did not run the firmware",
    6: "out of pre-drawn sensor noise",
    7: "more steps than rows",
    8: "out of memory",
}


class RunnerUnavailable(RuntimeError):
    """The shared library is not built."""


# fa_table_t of firmware/core/fa_tables.h: one ctypes layout for both in-process paths.
FaTable = lockstep.FaTable


_LIBS: dict[str, ctypes.CDLL] = {}


def load_library(path: Path = LIBRARY) -> ctypes.CDLL:
    key = str(path)
    if key in _LIBS:
        return _LIBS[key]
    if not Path(path).is_file():
        raise RunnerUnavailable(f"{path} not built (make -C firmware robust-lib)")
    lib = ctypes.CDLL(key)
    f = lib.fa_lockstep_run
    f.restype = ctypes.c_int
    dp = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [
        ctypes.c_void_p,  # tables
        ctypes.c_uint32,
        ctypes.c_char_p,  # plan
        ctypes.c_size_t,
        ctypes.c_uint32,  # mode
        ctypes.c_uint32,  # steps
        ctypes.c_uint32,  # after_fault
        ctypes.c_uint32,  # cap
        dp,
        dp,
        dp,
        dp,
        ctypes.POINTER(ctypes.c_uint8),
        ctypes.POINTER(ctypes.c_int32),
        ctypes.POINTER(ctypes.c_char_p),
    ]
    _LIBS[key] = lib
    return lib


class TableSet:
    """A complete encoded table set (codegen.Encoded list) as the C fa_table_t list the core boots on.

    Picklable as its encodings (a Dask task carries it); the C arrays are built where it runs."""

    def __init__(self, encs: list[codegen.Encoded]):
        self.encs = list(encs)
        by_name = {e.table.name: e.table.data for e in self.encs}
        self.y_ref = np.asarray(by_name["y_ref"][:, 0] + by_name["correction"][:, 0], float)
        self._c: tuple | None = None

    def __getstate__(self):
        return {"encs": self.encs, "y_ref": self.y_ref}

    def __setstate__(self, s):
        self.encs, self.y_ref, self._c = s["encs"], s["y_ref"], None

    def c_list(self):
        if self._c is None:
            keep: list = []
            self._c = (lockstep.fa_tables(self.encs, keep), keep)
        return self._c[0], len(self.encs)


class NotStarted(RuntimeError):
    """The firmware would not take the mode, arm or start on this arm (it faulted while the
    plant stood still: a reading out of range, ...)."""


@dataclass
class ArmRun:
    """One run: the measures (SIL checks' error_metrics), the fault, and the traces when kept."""

    mode: str
    rms_tip_error_m: float
    max_tip_error_m: float
    peak_voltage_V: float
    fault: str | None
    fault_step: int | None
    steps: int
    t: np.ndarray | None = None
    tip: np.ndarray | None = None
    tip_desired: np.ndarray | None = None
    volts: np.ndarray | None = None
    y: np.ndarray | None = None
    base: np.ndarray | None = None


def plan_bytes(arm: SilArm, readings: int) -> bytes:
    """The C plant node's plan (fast_node.write_plan, counters at 0) of a fresh plant."""
    fd, name = tempfile.mkstemp(prefix="flexarm-robust-", suffix=".plan")
    os.close(fd)
    try:
        fast_node.write_plan(Path(name), arm, None, readings, readings)
        return Path(name).read_bytes()
    finally:
        os.unlink(name)


def run_arm(
    design,
    tables: TableSet,
    arm: SilArm,
    mode: str,
    plan: bytes | None = None,
    traces: bool = False,
    lib: ctypes.CDLL | None = None,
) -> ArmRun:
    """The design's firmware (its tables) on the plant `arm` (a SilArm of the truth arm) for the
    default task in `mode` (ff, loop, both), lockstep. `plan`: the arm's plan, when the caller
    reuses one for several modes (the plant starts fresh from it each run)."""
    lib = lib or load_library()
    T = float(design.loop.sample_period)
    n_steps = grid_steps(design.task.end_time, T)
    cap = n_steps + AFTER_FAULT_STEPS + 1
    if plan is None:
        plan = plan_bytes(arm, cap + fast_node.NOISE_MARGIN)
    tip, y, base, volts = (np.empty(cap) for _ in range(4))
    state = np.empty(cap, np.uint8)
    info = (ctypes.c_int32 * 4)()
    why = ctypes.c_char_p()
    dp = ctypes.POINTER(ctypes.c_double)
    ptrs, count = tables.c_list()
    code = lib.fa_lockstep_run(
        ptrs,
        count,
        plan,
        len(plan),
        MODE_IDS[mode],
        n_steps,
        AFTER_FAULT_STEPS,
        cap,
        tip.ctypes.data_as(dp),
        y.ctypes.data_as(dp),
        base.ctypes.data_as(dp),
        volts.ctypes.data_as(dp),
        state.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
        info,
        ctypes.byref(why),
    )
    if code != 0:
        text = f"lockstep run ({mode}): {(why.value or b'').decode() or CODES.get(code, code)}"
        raise (NotStarted if code in (3, 4, 5) else RuntimeError)(text)
    rows = int(info[0])
    t = np.arange(rows) * T
    cols = {
        "t": t,
        "tip": tip[:rows],
        "tip_desired": desired_tip(design, t),
        "y": y[:rows],
        "y_desired": tables.y_ref[np.minimum(np.arange(rows), len(tables.y_ref) - 1)],
        "volts": volts[:rows],
    }
    m = rep.error_metrics(rep.Signals(cols))  # the SIL checks' measures
    fault = None
    if info[1] != 0:
        fault = FAULT_NAMES.get(int(info[1])) or f"code {int(info[1])}"
    out = ArmRun(
        mode,
        m["rms_tip_error_m"],
        m["max_tip_error_m"],
        m["peak_voltage_V"],
        fault,
        int(info[2]) if info[2] >= 0 else None,
        rows,
    )
    if traces:
        out.t, out.tip, out.tip_desired, out.volts = t, cols["tip"].copy(), cols["tip_desired"], cols["volts"].copy()
        out.y, out.base = cols["y"].copy(), base[:rows].copy()
    return out
