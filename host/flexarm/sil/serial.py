"""SIL of the serial arm: `flexarm sil CONFIG` on a dh_arm config with a [schedule].

The serial-arm firmware (`flexarm-serial`, built with the config's joint tables) streams the
joint set-points over CAN; the plant node here is the arm: N joint servos, each a first-order
lag with `[sil] servo_time_constant` (discretised exactly at the table period), carrying the
quasi-static arm of flexarm.statics (joint compliance, flexible links) under the scheduled wrist
load. Lockstep, one step per SYNC: the node sends every joint's encoder (JOINT_STATE), the wrist
wrench ^E w and the base wrench ^B w it exerts (WRENCH, 12 components), then SYNC; the firmware
answers with one JOINT_SETPOINT per joint and STATUS; the servos move toward those set-points.

Scenarios: `corrected` (the corrected table) and `nominal` (the uncorrected set-points, the
paper's uncorrected case), `stop` (a STOP request mid-run) and `drop` (the encoders stop mid-run:
sensor-timeout fault). Checks (`serial_checks`), all from the node's side (what it received, what
it reported on the bus, as float32):

* every set-point received is the stored table row of that run step (the firmware streams the
  table, nothing else), and the run ends in DONE without a fault;
* `corrected`, at every sample: the base-wrench error at the received set-points (the servos'
  rest) agrees with `flexarm correct --schedule` (statics.dh_joint_corrections) to 1e-6 of the
  largest scheduled load; at every settled sample (the set-point constant for long enough that
  the servo lag is below 1e-12 of its last change, `settle_steps`), so does the base-wrench error
  the node reported on the bus;
* `nominal`, at the settled samples: the reported error agrees with the uncorrected error of
  `flexarm correct` (at the nominal set-points) to 1e-6 of the load, and at the paper's case
  with Bicchi & Melchiorri's Tables 1.a / 2.a to their printed 4 decimals;
* `stop`, `drop`: the set-points after the stop or the fault are the last one before it, with
  the hold flag, every step (no jump, no silence), and the state is IDLE or the fault is
  SENSOR_TIMEOUT within FA_SENSOR_TIMEOUT_STEPS.

In the VM all scenarios share one boot, as the rack arm's.
"""

from __future__ import annotations

import itertools
import json
import math
import shlex
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import config, pipeline, protocol, statics
from ..config import DH_ARM, check_table
from ..paths import ROOT
from . import bus as sbus
from . import vm
from .harness import Firmware
from .tables import manifest

__all__ = [
    "SCENARIOS",
    "PAPER_UNCORRECTED",
    "SENSOR_TIMEOUT_STEPS",
    "settings",
    "refusal",
    "SerialPlant",
    "settle_steps",
    "Record",
    "SerialRun",
    "run_scenario",
    "serial_checks",
    "prepare",
    "execute",
    "run",
]

SCENARIOS = ("corrected", "nominal", "stop", "drop")
SENSOR_TIMEOUT_STEPS = 5  # FA_SENSOR_TIMEOUT_STEPS (controller.h)
HANDSHAKE_STEPS = 200
AFTER_STEPS = 10  # steps run past the end of the table (done: the last row is held)
WATCHDOG_MS = 2000  # flexarm-serial's watchdog bound in these runs
AFTER_EVENT_STEPS = 20  # steps run after a stop or a fault
# Bicchi & Melchiorri, Tables 1.a and 2.a: the wrench error (f_x, f_y, m_z) at the straight arm,
# n identical 1 m links, 10 N along y_E at the tip, wanted base wrench 10 N along y_B at x = n m.
PAPER_UNCORRECTED = {3: (1.1561, 0.0670, 0.0251), 5: (2.9975, 0.4598, 0.3657)}
PAPER_DIGITS = 1e-4  # one unit of the 4th decimal the paper prints
ERROR_COMPONENTS = (0, 1, 5)  # f_x, f_y, m_z of the planar examples


def settings(cfg) -> dict:
    """The dh_arm [sil] section with its defaults filled in (the section is optional)."""
    section = next(s for s in DH_ARM.sections if s.name == "sil")
    return check_table("sil", section, cfg.sil.to_dict() if "sil" in cfg else {})


def refusal(cfg) -> str | None:
    """Why a dh_arm config cannot run the serial SIL (None when it can)."""
    return pipeline.joint_refusal(cfg)


# ---------------------------------------------------------------------------------------------
# The plant.


class SerialPlant:
    """N first-order-lag joint servos and the quasi-static arm under the scheduled wrist load.

    The schedule's time is the run time (0 at START), as in the firmware. `q` are the joints'
    true positions (= the encoders: they sit before the joint springs), starting at the first
    waypoint's set-points.
    """

    def __init__(self, cfg):
        self.arm = statics.Arm.from_config(cfg)
        self.period = float(cfg.schedule.sample_period)
        self.tau = float(settings(cfg)["servo_time_constant"])
        self.gain = 1.0 - math.exp(-self.period / self.tau)  # exact ZOH of q' = (q_set - q) / tau
        wps = cfg.waypoint
        self.tw = np.array([w.time for w in wps])
        self.WE = np.array([w.wrench for w in wps])
        self.WD = np.array([w.wrench_desired for w in wps])
        self.q = np.array(wps[0].setpoint, dtype=float)

    def load(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(^E w, ^B w_d) of the schedule at run time t, linear between waypoints."""
        we = np.array([np.interp(t, self.tw, self.WE[:, j]) for j in range(6)])
        wd = np.array([np.interp(t, self.tw, self.WD[:, j]) for j in range(6)])
        return we, wd

    def base_wrench(self, q, t: float) -> np.ndarray:
        we, _ = self.load(t)
        return statics.wrench_recursion(self.arm, np.asarray(q, dtype=float), we).wrench[0]

    def follow(self, q_set) -> None:
        """One period of the servos toward the set-points."""
        self.q = self.q + self.gain * (np.asarray(q_set, dtype=float) - self.q)


def settle_steps(cfg) -> int:
    """Steps after which a servo's lag is below 1e-12 of the set-point's last change."""
    s = SerialPlant(cfg)
    return int(math.ceil(math.log(1e-12) / math.log(1.0 - s.gain)))


# ---------------------------------------------------------------------------------------------
# One run on the bus.


def _f32(x) -> float:
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


@dataclass
class Record:
    k: int  # run step
    t: float
    q_set: list  # set-points received in this step (per joint)
    hold: list
    q_enc: list  # encoders sent before the step (float32 as on the bus)
    w_wrist: list  # ^E w sent (float32)
    w_base: list  # ^B w sent (float32)
    state: int
    fault: int


@dataclass
class SerialRun:
    scenario: str
    records: list = field(default_factory=list)
    error: str | None = None
    event_step: int | None = None  # the step of the stop request or the first dropped encoder
    final_state: str | None = None
    final_fault: str | None = None
    firmware_rc: int | None = None
    wall_s: float = 0.0


class _Node:
    """The plant on the bus: frames out, the firmware's answer in."""

    def __init__(self, iface: str, plant: SerialPlant, bus=None):
        self.bus = bus if bus is not None else sbus.open_bus(iface)  # bus: one of this process
        self.plant = plant
        self.n = plant.arm.n
        self.sync = 0
        self.js_seq = [0] * self.n
        self.wr_seq = 0
        self.control_seq = 0
        self.ids = {name: protocol.frame_id(name) for name in ("JOINT_SETPOINT", "STATUS", "HEARTBEAT")}

    def send(self, name: str, values: dict) -> None:
        import can

        data = protocol.encode(name, values)
        self.bus.send(can.Message(arbitration_id=protocol.frame_id(name), data=data, is_extended_id=False))

    def control(self, request: str) -> None:
        self.control_seq = (self.control_seq + 1) % 256
        self.send(
            "CONTROL",
            {
                "request": protocol.code("CONTROL", "request", request),
                "control_mode": 0,
                "control_seq": self.control_seq,
            },
        )

    def sensors(self, t: float, encoders: bool = True) -> tuple[list, list, list]:
        """JOINT_STATE of every joint (unless dropped), WRENCH x 12; the float32 values sent."""
        q = [_f32(x) for x in self.plant.q]
        if encoders:
            for j in range(self.n):
                self.js_seq[j] = (self.js_seq[j] + 1) % 256
                self.send("JOINT_STATE", {"js_joint": j, "js_seq": self.js_seq[j], "js_position": q[j]})
        we, _ = self.plant.load(t)
        wb = self.plant.base_wrench(self.plant.q, t)
        self.wr_seq = (self.wr_seq + 1) % 256
        values = [_f32(x) for x in (*we, *wb)]
        for i, v in enumerate(values):
            self.send("WRENCH", {"wr_index": i, "wr_seq": self.wr_seq, "wr_value": v})
        return q, values[:6], values[6:]

    def step(self, timeout_s: float = 2.0) -> tuple[dict | None, dict]:
        """SYNC, then the frames up to this step's STATUS: (status, {joint: (position, hold)})."""
        self.sync += 1
        self.send("SYNC", {"sync_step": self.sync})
        sps: dict[int, tuple[float, int]] = {}
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if msg is None:
                break
            if msg.arbitration_id == self.ids["JOINT_SETPOINT"]:
                d = protocol.decode("JOINT_SETPOINT", bytes(msg.data))
                sps[int(d["sp_joint"])] = (float(d["sp_position"]), int(d["sp_hold"]))
            elif msg.arbitration_id == self.ids["STATUS"]:
                return protocol.decode("STATUS", bytes(msg.data)), sps
        return None, sps

    def close(self) -> None:
        self.bus.shutdown()


STATE = protocol.choices("STATUS", "state")
FAULT = protocol.choices("STATUS", "fault")


def _code(name: str) -> int:
    return protocol.code("STATUS", "state", name)


def run_scenario(
    name: str, cfg, firmware: tuple[str, ...], iface: str, out: Path, prefix: tuple[str, ...] = ()
) -> SerialRun:
    """One scenario: firmware and logger up, hand-shake (arm, start), the schedule, the end."""
    out.mkdir(parents=True, exist_ok=True)
    plant = SerialPlant(cfg)
    rows = int(round((plant.tw[-1] - plant.tw[0]) / plant.period)) + 1
    t0_steps = int(round(plant.tw[0] / plant.period))
    run = SerialRun(name)
    logger = sbus.logger(iface, out / "frames.log")
    node = _Node(iface, plant)
    # lockstep: the node paces the steps (a Python node under TCG takes tens of ms for one);
    # the watchdog is there for a node that vanished
    argv = tuple(prefix) + tuple(firmware) + ("--watchdog-ms", str(WATCHDOG_MS))
    argv += ("--nominal",) if name == "nominal" else ()
    fw = Firmware(argv).start(iface, "lockstep", out / "firmware.log")
    w0 = time.monotonic()
    try:
        run.error = _handshake(node, fw)
        if run.error is None:
            _schedule(node, run, rows + t0_steps, name)
    finally:
        node.close()
        run.firmware_rc = fw.stop()
        logger.stop()
        run.wall_s = time.monotonic() - w0
    if run.records:
        last = run.records[-1]
        run.final_state, run.final_fault = STATE.get(last.state), FAULT.get(last.fault)
    return run


def _handshake(node: _Node, fw) -> str | None:
    """Encoders and SYNC until IDLE, ARM until ARMED, then START: CONTROL goes out before the
    next SYNC on the same bus, so that SYNC is the run's step 0 (checked on its STATUS)."""
    for want, request in (("IDLE", None), ("ARMED", "ARM")):
        for i in range(HANDSHAKE_STEPS):
            if not fw.alive():
                return f"{request or 'boot'}: the firmware process has ended (see firmware.log)"
            if request is not None and i % 25 == 0:
                node.control(request)
            node.sensors(0.0)
            st, _ = node.step()
            if st is not None and int(st["state"]) == _code("FAULT"):
                return f"{request or 'boot'}: firmware in FAULT ({FAULT.get(int(st['fault']))})"
            if st is not None and int(st["state"]) == _code(want):
                break
        else:
            return f"{request or 'boot'}: not {want} after {HANDSHAKE_STEPS} steps"
    node.control("START")
    return None


def _schedule(node: _Node, run: SerialRun, steps: int, name: str) -> None:
    """The run: steps of the schedule plus AFTER_STEPS, with the scenario's event at mid-run."""
    event = steps // 2 if name in ("stop", "drop") else None
    k = 0
    end = steps + AFTER_STEPS
    while k < end:
        t = k * node.plant.period
        if event is not None and k == event:
            run.event_step = k
            end = k + AFTER_EVENT_STEPS
            if name == "stop":
                node.control("STOP")
        dropped = name == "drop" and event is not None and k >= event
        q_enc, w_wrist, w_base = node.sensors(t, encoders=not dropped)
        st, sps = node.step()
        if st is None:
            run.error = f"run step {k}: no STATUS from the firmware"
            return
        if k == 0 and int(st["state"]) != _code("RUNNING"):
            run.error = f"START: the run's first step is in state {STATE.get(int(st['state']))}"
            return
        q_set = [sps[j][0] if j in sps else math.nan for j in range(node.n)]
        hold = [sps[j][1] if j in sps else -1 for j in range(node.n)]
        run.records.append(Record(k, t, q_set, hold, q_enc, w_wrist, w_base, int(st["state"]), int(st["fault"])))
        if all(j in sps for j in range(node.n)):
            node.plant.follow(q_set)
        k += 1


# ---------------------------------------------------------------------------------------------
# Checks.


def _check(name: str, value, bound, ok: bool, note: str = "") -> dict:
    return {"name": name, "value": value, "bound": bound, "pass": bool(ok), "note": note}


def serial_checks(run: SerialRun, cfg, tables: dict) -> list[dict]:
    """The checks of one run (module doc); `tables` holds the stored joint tables (float32)."""
    out: list[dict] = []
    if run.error is not None or not run.records:
        return [_check("hand-shake and run", run.error or "no steps", None, False)]
    plant = SerialPlant(cfg)
    n = plant.arm.n
    table = tables["joint_nominal" if run.scenario == "nominal" else "joint_setpoint"]
    rows = table.shape[0]
    t0_steps = int(round(plant.tw[0] / plant.period))
    sc = statics.dh_joint_corrections(cfg)
    load = float(np.max(np.abs(plant.WE)))
    tol = 1e-6 * load
    settle = settle_steps(cfg)
    recs = [r for r in run.records if run.event_step is None or r.k < run.event_step]

    def row_of(k):
        return min(max(k - t0_steps, 0), rows - 1)

    streamed = max((float(np.max(np.abs(np.array(r.q_set) - table[row_of(r.k)]))) for r in recs), default=math.inf)
    out.append(_check("set-points received = the stored table row (rad or m)", streamed, 0.0, streamed == 0.0))
    if run.scenario in ("corrected", "nominal"):
        last = run.records[-1]
        ok = STATE.get(last.state) == "DONE" and last.fault == 0 and len(run.records) >= rows + t0_steps
        out.append(_check("run ends in DONE, no fault", f"{STATE.get(last.state)}/{FAULT.get(last.fault)}", "DONE", ok))

    def error_at(q, k):
        t = k * plant.period
        _, wd = plant.load(t)
        return wd - plant.base_wrench(q, t)

    def sample_of(k):
        return row_of(k)

    def settled(k):
        """The set-point row has not changed in the last `settle` steps."""
        if k < settle:
            return False
        rs = [row_of(j) for j in range(k - settle, k + 1)]
        return bool(np.all(table[rs] == table[rs[-1]]))

    if run.scenario == "corrected":
        e_ref = np.array([error_at(sc.q_corrected[sample_of(r.k)], r.k) for r in recs])
        e_set = np.array([error_at(r.q_set, r.k) for r in recs])
        d = float(np.max(np.abs(e_set - e_ref)))
        out.append(
            _check(
                "every sample: error at the received set-points - flexarm correct (N, N m)",
                d,
                tol,
                d <= tol,
                "1e-6 of the largest load; float32 storage of the set-points costs about 1e-7",
            )
        )
    if run.scenario in ("corrected", "nominal"):
        # the node's report of step k describes the servo state after step k - 1
        # (compared under the load of the report's own step: both sides see the same ^E w)
        pairs = [(a, b) for a, b in itertools.pairwise(recs) if settled(a.k)]
        if run.scenario == "corrected":
            q_ref = [sc.q_corrected[sample_of(a.k)] for a, _ in pairs]
        else:
            q_ref = [sc.q_nominal[sample_of(a.k)] for a, _ in pairs]
        rep = np.array([plant.load(b.t)[1] - np.array(b.w_base) for a, b in pairs])
        ref = np.array([error_at(q, b.k) for q, (a, b) in zip(q_ref, pairs)])
        d = float(np.max(np.abs(rep - ref))) if pairs else math.inf
        what = "the corrected" if run.scenario == "corrected" else "the uncorrected"
        out.append(
            _check(
                f"settled samples ({len(pairs)}): reported base-wrench error - {what} error of flexarm correct",
                d,
                tol,
                d <= tol,
                f"servo lag below 1e-12 after {settle} steps; the report is float32 (half an ulp of |^B w|)",
            )
        )
        paper = PAPER_UNCORRECTED.get(n)
        final_we, final_wd = plant.WE[-1], plant.WD[-1]
        paper_case = (
            paper is not None
            and np.allclose(final_we, [0, 10, 0, 0, 0, 0])
            and np.allclose(final_wd, [0, 10, 0, 0, 0, 10.0 * n])
        )
        if run.scenario == "nominal" and paper_case and pairs and paper is not None:
            e = rep[-1][list(ERROR_COMPONENTS)]
            dp = float(np.max(np.abs(e - np.array(paper))))
            out.append(
                _check(
                    "paper's uncorrected case (Tables 1.a/2.a): reported error (f_x, f_y, m_z) - paper",
                    dp,
                    PAPER_DIGITS,
                    dp <= PAPER_DIGITS,
                    f"reported {np.round(e, 5).tolist()}, paper {list(paper)}",
                )
            )
        if run.scenario == "corrected" and pairs:
            e = float(np.max(np.abs(rep[-1])))
            out.append(_check("corrected: reported error at the last sample (N, N m)", e, tol, e <= tol))
    if run.scenario in ("stop", "drop"):
        ev = run.event_step
        after = [r for r in run.records if ev is not None and r.k >= ev]
        want = "IDLE" if run.scenario == "stop" else "FAULT"
        first = next((r for r in after if STATE.get(r.state) == want), None)
        # the set-point of the last step before the stop or the fault is the one to hold
        before = next((r for r in reversed(run.records) if first is not None and r.k < first.k), None)
        held = [r for r in after if first is not None and r.k >= first.k]
        ok = before is not None and bool(held)
        jump = (
            max(float(np.max(np.abs(np.array(r.q_set) - np.array(before.q_set)))) for r in held)
            if ok and before is not None
            else math.inf
        )
        flags = ok and all(all(h == 1 for h in r.hold) for r in held)
        out.append(
            _check(
                f"after the {run.scenario}: every step the last set-point, hold flag (rad or m)",
                jump,
                0.0,
                ok and jump == 0.0 and flags and len(held) >= AFTER_EVENT_STEPS - SENSOR_TIMEOUT_STEPS - 1,
                f"{len(held)} steps held",
            )
        )
        if run.scenario == "drop":
            f = first.k - ev if first is not None and ev is not None else None
            ok = f is not None and first is not None and FAULT.get(first.fault) == "SENSOR_TIMEOUT"
            ok = ok and f is not None and f <= SENSOR_TIMEOUT_STEPS
            out.append(
                _check("encoders lost: SENSOR_TIMEOUT fault within its bound (steps)", f, SENSOR_TIMEOUT_STEPS, ok)
            )
        else:
            ok = first is not None and first.k - ev <= 1 and first.fault == 0
            out.append(_check("STOP: idle at once, no fault (steps)", first.k - ev if first else None, 1, ok))
    return out


# ---------------------------------------------------------------------------------------------
# Host and bus sides, as runner.prepare / runner.execute for the rack arm.

FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")


def _run(cmd: list[str], what: str) -> None:
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stdout + res.stderr).strip().splitlines()[-15:]
        raise RuntimeError(f"{what} failed ({shlex.join(cmd)}):\n" + "\n".join(tail))


def prepare(cfg_path: Path, names: list[str], out: Path) -> Path:
    """The config's joint tables and flexarm-serial linked with them, under out/prep; the plan."""
    prep = out / "prep"
    prep.mkdir(parents=True, exist_ok=True)
    snapshot = prep / "config.toml"
    snapshot.write_bytes(Path(cfg_path).read_bytes())
    config.load(snapshot)
    _run([*FLEXARM, "tables", str(snapshot), "--out", str(prep / "tables")], "joint tables")
    _run(
        [
            "make",
            "--no-print-directory",
            "-C",
            str(ROOT / "firmware"),
            "serial",
            f"BUILD={prep / 'firmware'}",
            f"JOINT_TABLES={prep / 'tables'}",
        ],
        "serial firmware build",
    )
    plan = {
        "config": str(snapshot.resolve()),
        "scenarios": list(names),
        "tables": str(prep / "tables"),
        "firmware": str(prep / "firmware" / "flexarm-serial"),
    }
    path = prep / "plan.json"
    path.write_text(json.dumps(plan, indent=2) + "\n")
    return path


def _read_tables(folder: Path, cfg) -> dict:
    """The stored joint tables as the firmware reads them (float32 -> float64), by name."""
    man = manifest(folder)
    if man["config_hash"] != cfg.hash:
        raise RuntimeError(f"{folder}: tables of another config")
    out = {}
    for t in man["tables"]:
        text = (Path(folder) / f"fa_table_{t['name']}.c").read_text()
        body = text.split("= {", 1)[1].split("};", 1)[0]
        vals = [v.strip() for v in body.replace("\n", " ").split(",") if v.strip()]
        if t["format"] == "f32":
            a = np.array([float(v.rstrip("f")) for v in vals], dtype=np.float32).astype(float)
        else:
            a = np.float32(t["scale"]) * np.array([int(v) for v in vals], dtype=np.float32) / np.float32(32768)
            a = a.astype(float)
        out[t["name"]] = a.reshape(t["rows"], t["cols"])
    return out


def execute(plan_path: Path, iface: str, out: Path, in_vm: bool, echo=print) -> int:
    plan = json.loads(Path(plan_path).read_text())
    cfg = config.load(plan["config"])
    tables = _read_tables(Path(plan["tables"]), cfg)
    prefix = ("chrt", "-f", "50") if in_vm else ()

    def one(name: str) -> SerialRun:
        return run_scenario(name, cfg, (plan["firmware"],), iface, out / name, prefix)

    return _judge(
        cfg, plan["config"], plan["scenarios"], tables, one, f"{iface} ({'VM' if in_vm else 'native'})", out, echo
    )


def _judge(cfg, cfg_name: str, names, tables: dict, one, bus: str, out: Path, echo) -> int:
    """Run each scenario (`one(name)`), judge it, write its report and records, then the top
    report and summary.txt; 0 when every check holds."""
    reports = []
    for name in names:
        echo(f"sil: start {name}")
        run = one(name)
        checks = serial_checks(run, cfg, tables)
        r = {
            "scenario": name,
            "config": cfg_name,
            "config_hash": cfg.hash,
            "bus": bus,
            "steps": len(run.records),
            "wall_s": run.wall_s,
            "final_state": run.final_state,
            "final_fault": run.final_fault,
            "firmware_rc": run.firmware_rc,
            "error": run.error,
            "settle_steps": settle_steps(cfg),
            "checks": checks,
            "pass": all(c["pass"] for c in checks),
        }
        (out / name / "records.json").write_text(json.dumps([r_.__dict__ for r_ in run.records]) + "\n")
        (out / name / "report.json").write_text(json.dumps(r, indent=2, default=float) + "\n")
        reports.append(r)
        echo(
            f"sil: {name}: {'pass' if r['pass'] else 'FAIL'} ({r['steps']} steps, {run.wall_s:.1f} s)"
            + ("" if r["pass"] else "; failed: " + ", ".join(c["name"] for c in checks if not c["pass"]))
        )
    top = {"config": cfg_name, "runs": reports, "all_pass": all(r["pass"] for r in reports)}
    (out / "report.json").write_text(json.dumps(top, indent=2, default=float) + "\n")
    lines = [f"{'scenario':<10} {'steps':>5}  {'state':<8} {'fault':<15} pass"]
    for r in reports:
        lines.append(
            f"{r['scenario']:<10} {r['steps']:>5}  {r['final_state'] or '-':<8} {r['final_fault'] or '-':<15} "
            f"{'yes' if r['pass'] else 'NO'}"
        )
        for c in r["checks"]:
            v = c["value"]
            vs = f"{v:.3g}" if isinstance(v, float) else str(v)
            b = c["bound"]
            bs = f"{b:.3g}" if isinstance(b, float) else str(b)
            lines.append(f"    {'ok ' if c['pass'] else 'BAD'} {c['name']}: {vs} (bound {bs})")
    table = "\n".join(lines)
    (out / "summary.txt").write_text(table + "\n")
    echo(table)
    return 0 if top["all_pass"] else 1


# ---------------------------------------------------------------------------------------------
# In process (`flexarm sil --bus lockstep`): the controller's shared library, no bus, no build.


class _CoreBus:
    """The bus as the node uses it (send, recv, shutdown), with the serial controller behind it:
    every frame to the controller, its step on a fresh SYNC, its frames back to the node; every
    frame logged in candump's format on the bus clock (one period per SYNC)."""

    def __init__(self, core, period_s: float):
        import collections

        self.core, self.period = core, float(period_s)
        self.queue: collections.deque = collections.deque()
        self.log: list[str] = []
        self.syncs = 0

    def _answer(self, frames) -> None:
        import can

        from .lockstep import candump_line

        for can_id, data in frames:
            self.log.append(candump_line(self.syncs * self.period, can_id, data))
            self.queue.append(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def send(self, msg, timeout=None) -> None:
        from .lockstep import candump_line

        data = bytes(msg.data)
        self.log.append(candump_line(self.syncs * self.period, msg.arbitration_id, data))
        fresh, answer = self.core.frame(msg.arbitration_id, data)
        self._answer(answer)
        if fresh:
            self._answer(self.core.step())
            self.syncs += 1

    def recv(self, timeout=None):
        return self.queue.popleft() if self.queue else None

    def shutdown(self) -> None:
        pass


class _InProcess:
    """The controller's stand-in for `_handshake`'s process checks: it never ends."""

    def alive(self) -> bool:
        return True


def run_in_process(name: str, cfg, encs, out: Path) -> SerialRun:
    """One scenario as run_scenario runs it, with the controller booted in this process on the
    joint set `encs`; frames.log into `out`."""
    from .lockstep import SarmCore

    out.mkdir(parents=True, exist_ok=True)
    plant = SerialPlant(cfg)
    rows = int(round((plant.tw[-1] - plant.tw[0]) / plant.period)) + 1
    t0_steps = int(round(plant.tw[0] / plant.period))
    run = SerialRun(name)
    core = SarmCore(encs, nominal=name == "nominal")
    if core.reason != "none":
        raise RuntimeError(f"the serial firmware refused the joint tables: {core.reason}")
    bus = _CoreBus(core, plant.period)
    node = _Node("", plant, bus=bus)
    w0 = time.monotonic()
    run.error = _handshake(node, _InProcess())
    if run.error is None:
        _schedule(node, run, rows + t0_steps, name)
    if core.dropped():
        run.error = f"the controller sent more frames in one call than its port keeps ({core.dropped()} lost)"
    run.wall_s = time.monotonic() - w0
    (out / "frames.log").write_text("".join(line + "\n" for line in bus.log))
    if run.records:
        last = run.records[-1]
        run.final_state, run.final_fault = STATE.get(last.state), FAULT.get(last.fault)
    return run


def execute_in_process(cfg, names: list[str], out: Path, echo=print) -> int:
    """The scenarios on the controller in this process, its joint set made here as `flexarm
    tables` makes it; the reports of `execute`. 0 when every check holds."""
    from ..commands.tables import generate
    from .inprocess import BUS, stored

    encs, _ = generate(cfg)
    tables = {e.table.name: stored(e) for e in encs}
    bus = f"{BUS} (in-process: the serial controller's shared library, no CAN)"
    echo(f"sil: bus {bus}")
    name = Path(cfg.path).name if cfg.path is not None else "<memory>"
    return _judge(cfg, name, names, tables, lambda n: run_in_process(n, cfg, encs, out / n), bus, out, echo)


def run(cfg_path: Path, names: list[str], out: Path, bus: str | None = None, echo=print) -> int:
    """Prepare on the host, then execute natively or in a throwaway VM. Exit status."""
    out = Path(out).resolve()
    for stale in (out / "report.json", out / "summary.txt"):
        stale.unlink(missing_ok=True)
    iface = bus or vm.native_interface()
    plan = prepare(Path(cfg_path), names, out)
    if iface is not None:
        return execute(plan, iface, out, in_vm=False, echo=echo)
    echo("sil: no CAN on this kernel: booting a throwaway VM (virtme-ng, TCG) with vcan0")
    cmd = [sys.executable, "-m", "flexarm.sil.serial", str(plan), str(out)]

    def on_line(line: str) -> None:
        if line.startswith("sil: ") and not line.startswith("sil: start"):
            echo(line)

    res = vm.run_in_vm(cmd, rwdir=out.parent, cwd=ROOT, echo=on_line)
    (out / "vm-console.log").write_text(res.output)
    if not (out / "report.json").exists():
        raise RuntimeError(f"the VM run wrote no report (exit {res.returncode}); see {out / 'vm-console.log'}")
    echo(f"sil: VM boot and run {res.boot_and_run_s:.0f} s (host wall clock)")
    echo((out / "summary.txt").read_text().rstrip())
    return res.returncode


def _main(argv: list[str]) -> int:
    """Inside the VM: `python -m flexarm.sil.serial PLAN OUT` on vcan0."""
    try:
        return execute(Path(argv[0]), vm.VM_IFACE, Path(argv[1]), in_vm=True, echo=lambda s: print(s, flush=True))
    except Exception as exc:
        import traceback

        traceback.print_exc()
        print(f"sil: error inside the VM: {exc}", flush=True)
        return 1


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
