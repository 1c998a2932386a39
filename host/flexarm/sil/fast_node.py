"""The lockstep run of the plant node in C (firmware/sil/plant_node.c, `flexarm-plant-node`).

In the throwaway VM the Python node costs about 4.5 ms of host wall time per control step
(python-can and cantools per frame, numpy's small mat-vecs under TCG), the C node a small
fraction of it. The Python node stays the reference and does the hand-shake; for the run
itself it hands over to the C program:

* `write_plan` writes everything the C node executes, prepared here from the SilArm and the
  PlantNode as they stand after the hand-shake: the plant's part (`rig.RigStepper.plan`: the
  exact-ZOH systems with SI inputs, the output rows, the rig's effects, the tip loads per step,
  the sensor scales and errors and the sensor noise drawn from a copy of the plant's seeded
  generator in the order SilArm.sensors draws it), the SENSORS signal limits, scales and
  invalid codes from the DBC (cantools), the drop mask and stop step of the scenario, and the
  protocol counters to continue from.
* the C node runs START until RUNNING, one lockstep per step until the task (or a fault plus
  AFTER_FAULT_STEPS) ends, then STOP and one still step, exactly as harness._run_lockstep and
  PlantNode.lockstep do, and writes one record per step and every frame it sent or received.
* `read_results` turns those into the same Run: StepRecords with the COMMAND and STATUS decoded
  by the Python codec, every received frame replayed through PlantNode._take (rejections,
  lost commands, status counters, heartbeat), and the fault found by run.observe.

Garbage injection (random frames from a second socket) and the real-time run stay on the
Python node (`eligible`). `tests/host/test_sil_fast_node.py` ties the C stepper to SilArm.
"""

from __future__ import annotations

import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from ..paths import PLANT_NODE
from . import bus as sbus
from . import run as h
from .plant_node import PlantNode, StepRecord

__all__ = [
    "EXECUTABLE",
    "MAGIC",
    "VERSION",
    "HEADER_INTS",
    "HEADER_DOUBLES",
    "RECORD",
    "FRAME",
    "F_READING",
    "F_SENT",
    "F_COMMAND",
    "F_STATUS",
    "END_OK",
    "END_START",
    "END_SILENT",
    "CAN_EFF_MASK",
    "NOISE_MARGIN",
    "eligible",
    "available",
    "write_plan",
    "run_stepper",
    "PlantNodeResult",
    "read_results",
    "replay",
    "LOG_IN_NODE",
    "run_lockstep",
]

EXECUTABLE = PLANT_NODE
MAGIC, VERSION = b"FAPN", 2
HEADER_INTS = (
    "nsteps",
    "ndrop",
    "stop_at",
    "sensor_seq",
    "sync_step",
    "control_seq",
    "handshake_max",
    "after_fault",
    "silent_max",
    "enc_invalid",
    "strain_invalid",
    "force_invalid",
    "moment_invalid",
)
HEADER_DOUBLES = (
    "timeout",
    "strain_per_unit",
    "volts",
    "enc_lo",
    "enc_hi",
    "strain_lo",
    "strain_hi",
    "force_lo",
    "force_hi",
    "force_scale",
    "force_offset",
    "moment_lo",
    "moment_hi",
    "moment_scale",
    "moment_offset",
    "volt_scale",
    "volt_offset",
)
RECORD = np.dtype(
    [
        ("k", "<i4"),
        ("flags", "<u4"),
        ("tip", "<f8"),
        ("base", "<f8"),
        ("y", "<f8"),
        ("encoder_counts", "<i4"),
        ("nrx", "<u4"),
        ("root_strain", "<f8"),
        ("tip_force", "<f8"),
        ("tip_moment", "<f8"),
        ("volts", "<f8"),
        ("command", "u1", 8),
        ("status", "u1", 8),
    ]
)
FRAME = np.dtype([("id", "<u4"), ("dlc", "u1"), ("dir", "u1"), ("pad", "u1", 2), ("data", "u1", 8), ("t", "<f8")])
F_READING, F_SENT, F_COMMAND, F_STATUS = 1, 2, 4, 8
END_OK, END_START, END_SILENT = 0, 1, 2
CAN_EFF_MASK = 0x1FFFFFFF  # 29-bit id of an extended frame (linux/can.h)
NOISE_MARGIN = 16  # readings beyond the longest run the plan allows
assert RECORD.itemsize == 88 and FRAME.itemsize == 24


def eligible(scenario) -> bool:
    """Runs the C node does: lockstep, without garbage injection or a SYNC stop."""
    return (
        scenario.timing == "lockstep"
        and not scenario.faults.garbage_per_step
        and scenario.faults.sync_stop_at_step is None
    )


def available(exe: Path = EXECUTABLE) -> bool:
    return Path(exe).is_file()


def _signal_limits(codec, name: str) -> tuple[float, float, float, float, int]:
    s = codec._range[name]
    return float(s.minimum), float(s.maximum), float(s.scale), float(s.offset), -(2 ** (s.length - 1))


def write_plan(
    path: Path,
    plant,
    node: PlantNode | None,
    n_steps: int,
    readings: int,
    drop=None,
    stop_at: int | None = None,
    handshake_max: int = 300,
    after_fault: int = 20,
    silent_max: int = 20,
) -> None:
    """The C node's input: its part (the SENSORS limits, scales and invalid codes from the DBC,
    the protocol counters, the drop mask and stop step), then the plant's as it stands (state,
    outputs, step count, firmware/sil/plant_step.h) with `readings` noise draws from a copy of
    its generator (the plant's own generator is not advanced)."""
    from .codec import Codec

    codec = node.codec if node is not None else Codec(plant.strain_per_unit)
    enc = _signal_limits(codec, "encoder_counts")
    strain = _signal_limits(codec, "root_strain_raw")
    force = _signal_limits(codec, "tip_force")
    moment = _signal_limits(codec, "tip_moment")
    volt = codec.db.get_message_by_name("COMMAND").get_signal_by_name("armature_voltage")
    drop = np.zeros(0, np.uint8) if drop is None else np.asarray(drop, bool).astype(np.uint8)
    ints = dict(
        nsteps=n_steps,
        ndrop=len(drop),
        stop_at=-1 if stop_at is None else int(stop_at),
        sensor_seq=node.sensor_seq if node else 0,
        sync_step=node.sync_step if node else 0,
        control_seq=node.control_seq if node else 0,
        handshake_max=handshake_max,
        after_fault=after_fault,
        silent_max=silent_max,
        enc_invalid=enc[4],
        strain_invalid=strain[4],
        force_invalid=force[4],
        moment_invalid=moment[4],
    )
    dbl = dict(
        timeout=node.timeout if node else 0.5,
        strain_per_unit=codec.strain_per_unit,
        volts=node.volts if node else 0.0,
        enc_lo=enc[0],
        enc_hi=enc[1],
        strain_lo=strain[0],
        strain_hi=strain[1],
        force_lo=force[0],
        force_hi=force[1],
        force_scale=force[2],
        force_offset=force[3],
        moment_lo=moment[0],
        moment_hi=moment[1],
        moment_scale=moment[2],
        moment_offset=moment[3],
        volt_scale=float(volt.scale),
        volt_offset=float(volt.offset),
    )
    assert tuple(ints) == HEADER_INTS and tuple(dbl) == HEADER_DOUBLES
    blob = b"".join(
        [
            MAGIC,
            struct.pack("<I", VERSION),
            struct.pack(f"<{len(HEADER_INTS)}i", *(int(v) for v in ints.values())),
            struct.pack(f"<{len(HEADER_DOUBLES)}d", *(float(v) for v in dbl.values())),
            plant.plan(readings),
            drop.tobytes(),
        ]
    )
    Path(path).write_bytes(blob)


def run_stepper(plant, volts, work: Path, exe: Path = EXECUTABLE, timing: list | None = None) -> np.ndarray:
    """The C stepper alone (no bus): per volts value one reading, then one step. Rows:
    encoder counts, root strain, wrist force, wrist moment, then the outputs after the step
    (SilArm.OUTPUTS). `timing`, a list: the stepper's own report of its time per step (ns) is
    appended to it."""
    volts = np.asarray(volts, float)
    work = Path(work)
    (work / "stepper.plan").write_bytes(plant.plan(len(volts)))
    (work / "volts.bin").write_bytes(volts.astype("<f8").tobytes())
    res = subprocess.run(
        [
            str(exe),
            "--stepper",
            str(work / "stepper.plan"),
            "--volts",
            str(work / "volts.bin"),
            "--out",
            str(work / "stepper.out"),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    if timing is not None:
        timing.append(float(res.stderr.split(", ")[1].split()[0]))
    return np.fromfile(work / "stepper.out", "<f8").reshape(len(volts), 4 + len(plant.OUTPUTS))


@dataclass
class PlantNodeResult:
    end: int
    error_step: int
    records: np.ndarray
    frames: np.ndarray
    counters: dict
    loop_s: float
    volts: float


def read_results(path: Path) -> PlantNodeResult:
    raw = Path(path).read_bytes()
    if raw[:4] != b"FAPR":
        raise RuntimeError(f"{path}: not a plant-node result")
    head = struct.unpack_from("<12I", raw, 4)
    loop_s, volts = struct.unpack_from("<2d", raw, 52)
    nrec, nframes = head[2], head[3]
    off = 68
    records = np.frombuffer(raw, RECORD, nrec, off)
    frames = np.frombuffer(raw, FRAME, nframes, off + nrec * RECORD.itemsize)
    keys = (
        "steps",
        "commands_missing",
        "status_missing",
        "sensors_dropped",
        "sensor_seq",
        "sync_step",
        "control_seq",
        "draws",
    )
    return PlantNodeResult(
        head[0],
        struct.unpack("<i", struct.pack("<I", head[1]))[0],
        records,
        frames,
        dict(zip(keys, head[4:12])),
        loop_s,
        volts,
    )


def _message(fr) -> can.Message:
    cid = int(fr["id"])
    dlc = int(fr["dlc"])
    return can.Message(
        arbitration_id=cid & CAN_EFF_MASK if cid & 0x80000000 else cid & 0x7FF,
        is_extended_id=bool(cid & 0x80000000),
        is_remote_frame=bool(cid & 0x40000000),
        is_error_frame=bool(cid & 0x20000000),
        dlc=dlc,
        data=bytes(fr["data"][: min(dlc, 8)]),
    )


def replay(res: PlantNodeResult, node: PlantNode) -> list[StepRecord]:
    """The C node's run as the Python node would have seen it: every received frame through
    PlantNode._take, the counters added, one StepRecord per record (COMMAND and STATUS decoded
    by the Python codec)."""
    rx = [_message(fr) for fr in res.frames if fr["dir"] == 0]
    ids = {node.codec.db.get_message_by_name(n).frame_id: n for n in ("COMMAND", "STATUS")}
    newest: dict[str, bytes | None] = {"COMMAND": None, "STATUS": None}  # payload of the newest one taken
    out, done = [], 0
    for r in res.records:
        for msg in rx[done : int(r["nrx"])]:
            if node._take(msg) in newest and msg.arbitration_id in ids:
                newest[ids[msg.arbitration_id]] = bytes(msg.data)
        done = int(r["nrx"])
        flags = int(r["flags"])
        sensors = None
        if flags & F_READING:
            sensors = {
                "encoder_counts": int(r["encoder_counts"]),
                "root_strain": float(r["root_strain"]),
                "tip_force": float(r["tip_force"]),
                "tip_moment": float(r["tip_moment"]),
            }
        # the step's COMMAND and STATUS are the newest ones taken when its wait ended (as in
        # PlantNode.wait_reply); the record's copies of their payloads must say so
        cmd = node.last_command if flags & F_COMMAND else None
        st = node.status.last if flags & F_STATUS else None
        if (cmd is not None and newest["COMMAND"] != bytes(r["command"])) or (
            st is not None and newest["STATUS"] != bytes(r["status"])
        ):
            raise RuntimeError(f"plant node (C): step {int(r['k'])}: COMMAND/STATUS differ from the frames received")
        out.append(
            StepRecord(
                int(r["k"]),
                {"tip": float(r["tip"]), "base": float(r["base"]), "y": float(r["y"])},
                sensors,
                bool(flags & F_SENT),
                float(r["volts"]),
                cmd,
                st,
            )
        )
    for msg in rx[done:]:
        node._take(msg)
    c = res.counters
    node.counters.steps += c["steps"]
    node.counters.commands_missing += c["commands_missing"]
    node.counters.status_missing += c["status_missing"]
    node.counters.sensors_dropped += c["sensors_dropped"]
    node.sensor_seq, node.sync_step, node.control_seq = c["sensor_seq"], c["sync_step"], c["control_seq"]
    node.volts = res.volts
    return out


# Where the frame log comes from during the C node's run: the C node's own socket (every frame
# it sent, every frame the others sent; written at the end) or the candump process throughout.
LOG_IN_NODE = True


def run_lockstep(
    argv, iface: str, node: PlantNode, run, n_steps: int, drop, out_dir: Path, logger, say=lambda text: None
):
    """The task on the C node, from START to the still step after STOP (harness.run_scenario
    after a good hand-shake). Fills `run` as harness._run_lockstep would and stops `logger`.
    Returns `finish()`, to call once the firmware has stopped: the frames after the C node's
    (the firmware's 0 V COMMAND and STATUS at SIGTERM), logged by a second candump, go to the
    end of frames.log."""
    out_dir = Path(out_dir)
    plan, result, log = out_dir / "plant-node.plan", out_dir / "plant-node.out", out_dir / "plant-node.log"
    readings = n_steps + h.AFTER_FAULT_STEPS + h.HANDSHAKE_STEPS_MAX + NOISE_MARGIN
    write_plan(
        plan,
        node.plant,
        node,
        n_steps,
        readings,
        drop,
        node.faults.stop_at_step,
        h.HANDSHAKE_STEPS_MAX,
        h.AFTER_FAULT_STEPS,
        h.SILENT_STEPS_MAX,
    )
    node.close()  # a socket nobody reads would queue every frame of the run
    logger_running = True
    try:
        if LOG_IN_NODE:
            logger.stop()
            logger_running = False
        cmd = [*map(str, argv), "--iface", iface, "--in", str(plan), "--out", str(result)]
        say("loop-begin")
        proc = subprocess.run(
            cmd + (["--log", str(log)] if LOG_IN_NODE else []), stdin=subprocess.DEVNULL, capture_output=True, text=True
        )
        say("loop-end")
    finally:
        if logger_running:
            logger.stop()
    tail_path = out_dir / "frames-tail.log"
    tail = sbus.logger(iface, tail_path) if LOG_IN_NODE else None

    def finish() -> None:
        if tail is not None:
            tail.stop()
            with open(out_dir / "frames.log", "ab") as fh:
                fh.write(tail_path.read_bytes())
            tail_path.unlink()

    try:
        _collect(proc, result, log, plan, run, node, n_steps, h)
    except BaseException:
        finish()
        raise
    return finish


def _collect(proc, result: Path, log: Path, plan: Path, run, node: PlantNode, n_steps: int, h) -> None:
    """Fill `run` from the C node's records (harness._run_lockstep's outcome)."""
    out_dir = result.parent
    if proc.returncode != 0:
        run.error = f"plant node (C) failed with exit status {proc.returncode}: {proc.stderr.strip()[-300:]}"
        return
    res = read_results(result)
    if LOG_IN_NODE:  # the hand-shake's frames (candump), then the run's
        with open(out_dir / "frames.log", "ab") as fh:
            fh.write(log.read_bytes())
        log.unlink()
    over = False
    for rec in replay(res, node):
        if over:
            raise RuntimeError("plant node (C): records after the end of the run")
        over = h.observe(run, rec, n_steps)
    run.wall_s = res.loop_s
    if res.end == END_START:
        run.error = f"START: not running after {h.HANDSHAKE_STEPS_MAX} steps"
    elif res.end == END_SILENT:
        run.error = f"the firmware stopped answering at step {res.error_step}"
    elif not over:
        raise RuntimeError("plant node (C): the run ended before the task did")
    for p in (plan, result):
        p.unlink()
