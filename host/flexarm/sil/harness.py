"""SIL harness: firmware + plant node + logger on one bus, scenario by scenario.

A scenario is one run of the default task with one law mode, one lambda, one timing and one
kind of injected fault. `run_scenario` starts the firmware's Linux build on the bus, a candump
logger and the plant node; hands the firmware through the supervisor (set mode, arm, start) with
CONTROL frames; runs the task to its end (or to a fault); and returns what it saw. The checks
(`checks.py`) are computed from the plant's side (true tip, true lambda-output, the volts the
plant received), never from what the firmware says about itself.

All scenarios share one bus, so in a VM the whole acceptance list runs in one boot.
"""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..timegrid import steps
from . import bus as sbus
from . import fast_node
from .codec import Codec
from .plant_node import Faults, PlantNode, StepRecord, open_node

MODE_NAMES = {"ff": "FEEDFORWARD", "loop": "LOOP", "both": "BOTH"}
MODE_IDS = {"ff": 1, "loop": 2, "both": 3}
STATE_NAMES = {0: "BOOT", 1: "IDLE", 2: "ARMED", 3: "RUNNING", 4: "DONE", 5: "FAULT"}
FAULT_NAMES = {0: None, 1: "TABLE_CRC", 2: "TABLE_SCHEMA", 3: "SENSOR_TIMEOUT", 4: "SENSOR_RANGE",
               5: "DIVERGENCE", 6: "DEADLINE", 7: "NONFINITE", 8: "WATCHDOG"}
RUNNING, DONE, FAULT = 3, 4, 5
HANDSHAKE_STEPS_MAX = 300     # steps allowed for each of boot -> idle, set mode, arm, start
REPEAT_EVERY = 25             # a request the firmware has not acted on is sent again
AFTER_FAULT_STEPS = 20        # steps still run after a fault, to see that 0 V holds
HANDSHAKE_WALL_S = 60.0       # wall time allowed for the whole hand-shake
SILENT_STEPS_MAX = 20         # lockstep: consecutive steps without a COMMAND end the run
SYNC_WATCHDOG_S = 0.1         # flexarm-linux's watchdog bound in lockstep (WATCHDOG_LOCKSTEP_US)
LATE_START_S = 2.0            # "late": firmware started after the node (lockstep must not care);
                              # longer than a normal start-up in the VM (0.2-1.5 s), so that its
                              # first answer tells a delayed start from a slow one


@dataclass(frozen=True)
class Scenario:
    """One SIL run. `expect` names the set of checks the run is judged by."""
    name: str
    mode: str = "both"                 # ff | loop | both
    timing: str = "lockstep"           # lockstep | realtime
    lam: float | None = None           # None: the config's loop.lambda
    faults: Faults = Faults()
    expect: str = "nominal"            # nominal | divergence | drop | stop | garbage | realtime | late
                                       # | nosync
    doc: str = ""
    firmware_delay_s: float = 0.0      # the firmware process starts this long after the plant node


MAIN_SCENARIOS = ("both", "ff", "loop")


def sil_settings(cfg) -> dict:
    """The [sil] section with its defaults filled in (the section is optional)."""
    from ..config import RACK_ARM, _check_table
    section = next(s for s in RACK_ARM.sections if s.name == "sil")
    given = cfg.sil.to_dict() if "sil" in cfg else {}
    return _check_table("sil", section, given)


def scenarios(cfg) -> dict[str, Scenario]:
    """The acceptance scenarios, parametrised by the config's [sil] section."""
    s = sil_settings(cfg)
    seed = cfg.sensors.seed
    main = s["mode"]
    stop_step = steps(s["stop_time"], cfg.loop.sample_period)
    out = [
        Scenario("both", "both", doc="default task, feed-forward plus lambda-loop"),
        Scenario("ff", "ff", doc="default task, feed-forward only"),
        Scenario("loop", "loop", doc="default task, lambda-loop only"),
        Scenario("unstable", main, lam=s["unstable_lambda"], expect="divergence",
                 doc="lambda above lambda0 (allow_unstable): divergence fault and 0 V, not saturation"),
        Scenario("drop", main, faults=Faults(drop_sensor_fraction=s["drop_fraction"], seed=seed + 101),
                 expect="drop", doc="a fraction of the SENSORS frames dropped"),
        Scenario("stop", main, faults=Faults(stop_at_step=stop_step, seed=seed), expect="stop",
                 doc="the plant stops mid-run (no sensors, SYNC goes on): sensor-timeout fault and 0 V"),
        Scenario("garbage", main, faults=Faults(garbage_per_step=s["garbage_per_step"], seed=seed + 202),
                 expect="garbage", doc="invalid frames on the bus: rejected and counted, output unchanged"),
        Scenario("realtime", main, timing="realtime", expect="realtime",
                 doc="the default task on the wall clock at the loop rate"),
        Scenario("nosync", main, faults=Faults(sync_stop_at_step=stop_step, seed=seed), expect="nosync",
                 doc="the SYNC frames stop mid-run (sensors go on): watchdog fault and 0 V within its bound"),
        Scenario("late", main, expect="late", firmware_delay_s=LATE_START_S,
                 doc=f"firmware started {LATE_START_S} s after the plant node: the same signals as the clean run"),
    ]
    return {sc.name: sc for sc in out}


# ---------------------------------------------------------------------------------------------
# The firmware process.

@dataclass(frozen=True)
class Firmware:
    """How to start one firmware build: argv before the bus and timing options.

    `start(iface, timing, log_path)` returns a handle with `stop() -> exit status`; a test
    double with the same two methods can stand in for the binary.
    """
    argv: tuple[str, ...]
    realtime_args: tuple[str, ...] = ()     # appended for runs on the firmware's own clock

    def command(self, iface: str, timing: str) -> list[str]:
        """flexarm-linux steps on SYNC with --lockstep, else on its own clock."""
        return [*self.argv, "--iface", iface] + (["--lockstep"] if timing == "lockstep" else
                                                  list(self.realtime_args))

    def start(self, iface: str, timing: str, log_path: Path, delay_s: float = 0.0) -> "FirmwareProcess":
        """The process; with `delay_s` it sleeps that long first (the node is already stepping)."""
        cmd = self.command(iface, timing)
        if delay_s > 0:
            cmd = ["sh", "-c", f'sleep {delay_s:g} && exec "$0" "$@"', *cmd]
        return FirmwareProcess(cmd, log_path)


class FirmwareProcess:
    def __init__(self, argv: list[str], log_path: Path):
        self._log = open(log_path, "wb")
        self.started = time.monotonic()     # the launch (any start delay comes after it)
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


# ---------------------------------------------------------------------------------------------
# One run.

@dataclass
class Run:
    """What the harness collected in one scenario."""
    scenario: Scenario
    records: list = dataclasses.field(default_factory=list)     # StepRecord per running step
    fault: str | None = None
    fault_step: int | None = None
    final_state: str | None = None
    wall_s: float = 0.0
    error: str | None = None              # hand-shake or process failure, None when clean
    firmware_rc: int | None = None
    node: PlantNode | None = None
    heartbeat: dict | None = None
    plant_node: str = "python"            # which node ran the task: "python" or "c" (fast_node)
    firmware_started: float | None = None  # time.monotonic() at the firmware's launch


def _state(st) -> int | None:
    return int(st["state"]) if st is not None else None


def _handshake(node: PlantNode, mode: str, step, alive=lambda: True) -> str | None:
    """Boot -> idle, set mode, arm. Returns an error text, or None when armed. Gives up at
    once when the firmware process has ended, and after HANDSHAKE_WALL_S of wall time."""
    deadline = time.monotonic() + HANDSHAKE_WALL_S

    def until(want, request=None, mode_name="UNCHANGED"):
        for i in range(HANDSHAKE_STEPS_MAX):
            if request is not None and i % REPEAT_EVERY == 0:
                node.send_control(request, mode_name)
            if not alive():
                return f"{request or 'boot'}: the firmware process has ended (see firmware.log)"
            if time.monotonic() > deadline:
                return f"{request or 'boot'}: no answer within {HANDSHAKE_WALL_S:.0f} s"
            step()
            st = node.status.last
            if _state(st) == FAULT:
                return f"{request or 'boot'}: firmware in FAULT ({FAULT_NAMES.get(int(st['fault']))})"
            if want(st):
                return None
        last = STATE_NAMES.get(_state(node.status.last), "no STATUS")
        return f"{request or 'boot'}: not done after {HANDSHAKE_STEPS_MAX} steps (firmware state {last})"

    def arm():
        # The observer runs from ARM on: reset the plant (at rest, noise re-seeded) here, so
        # that what the firmware sees does not depend on how long it took to boot. The firmware
        # seeds its observer at ARM from the latest SENSORS frame (encoder, wrist loads), so one
        # step first sends a reading of the re-seeded generator: without it, the reading drawn
        # before the reset (its noise depends on the boot time) leaked into the run.
        node.plant.reset()
        step()
        return until(lambda st: _state(st) == 2, "ARM")

    return (until(lambda st: _state(st) == 1)
            or until(lambda st: _state(st) == 1 and int(st["mode"]) == MODE_IDS[mode], "SET_MODE", MODE_NAMES[mode])
            or arm())


def task_steps(cfg, duration: float | None = None) -> int:
    """Control steps of the task (or of its first `duration` seconds)."""
    end = cfg.task.end_time if duration is None else min(duration, cfg.task.end_time)
    return steps(end, cfg.loop.sample_period)


def run_scenario(sc: Scenario, cfg, fw, iface: str, plant, out_dir: Path,
                 duration: float | None = None, progress=None, plant_node: tuple | None = None,
                 echo=None) -> Run:
    """Run one scenario on `iface` with `plant`; frames to out_dir/frames.log, firmware output
    to out_dir/firmware.log. `fw.start(iface, timing, log_path)` starts the firmware.

    `plant_node`: the C node's command (argv, `fast_node`); when given and the scenario is one it
    runs, the Python node does the hand-shake and the C node the task. `echo(text)` is told
    "loop-begin" and "loop-end" around the task's steps (the VM's host marks its wall time)."""
    s = sil_settings(cfg)
    period = cfg.loop.sample_period
    n_steps = task_steps(cfg, duration)
    lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
    codec = Codec(strain_per_unit=plant.strain_per_unit)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = Run(sc)
    use_c = plant_node is not None and fast_node.eligible(sc)
    drop = np.random.default_rng(sc.faults.seed).random(n_steps) < sc.faults.drop_sensor_fraction
    logger = sbus.logger(iface, out_dir / "frames.log")
    node = open_node(iface, plant, codec, period, lam, sc.faults, s["command_timeout"])
    run.node = node
    firmware = (fw.start(iface, sc.timing, out_dir / "firmware.log", sc.firmware_delay_s) if sc.firmware_delay_s
                else fw.start(iface, sc.timing, out_dir / "firmware.log"))
    run.firmware_started = getattr(firmware, "started", None)
    say = echo or (lambda text: None)
    handed_over = False
    finish_c = None
    try:
        alive = getattr(firmware, "alive", lambda: True)
        if sc.timing == "lockstep":
            run.error = _handshake(node, sc.mode, lambda: node.lockstep(-1, advance=False), alive)
            if run.error is None and use_c:
                handed_over = True
                run.plant_node = "c"
                finish_c = fast_node.run_lockstep(plant_node, iface, node, run, n_steps, drop, out_dir,
                                                  logger, say)
            elif run.error is None:
                say("loop-begin")
                _run_lockstep(node, run, n_steps, drop, progress)
                say("loop-end")
        else:
            run.error = _handshake(node, sc.mode, lambda: _rt_idle(node, period), alive)
            if run.error is None:
                say("loop-begin")
                _run_realtime(node, run, n_steps, drop, progress)
                say("loop-end")
        if not handed_over:              # the C node ends its run with the same two steps
            node.send_control("STOP")
            if sc.timing == "lockstep":
                node.lockstep(-1, advance=False)
            else:
                _rt_idle(node, period)
    finally:
        run.firmware_rc = firmware.stop()
        node.close()
        if not handed_over:
            logger.stop()
        elif finish_c is not None:
            finish_c()
    run.heartbeat = node.heartbeat
    run.final_state = STATE_NAMES.get(_state(node.status.last))
    return run


def _rt_idle(node: PlantNode, period: float) -> None:
    """A real-time hand-shake tick: the plant at rest sends sensors; wait one period."""
    node.send_sensors(node.plant.sensors())
    time.sleep(period)
    node.drain()


def _observe(run: Run, rec: StepRecord, n_steps: int) -> bool:
    """Keep the record; note a fault; True when the run is over."""
    run.records.append(rec)
    st = rec.status
    if _state(st) == FAULT and run.fault_step is None:
        run.fault = FAULT_NAMES.get(int(st["fault"]), f"code {int(st['fault'])}")
        run.fault_step = rec.k
    if run.fault_step is not None:
        return rec.k - run.fault_step >= AFTER_FAULT_STEPS
    return rec.k >= n_steps - 1


def _run_lockstep(node: PlantNode, run: Run, n_steps: int, drop, progress) -> None:
    # START, then still steps until the firmware reports RUNNING: that step's command is the
    # first of the task, applied from t = 0.
    node.send_control("START")
    for _ in range(HANDSHAKE_STEPS_MAX):
        truth = node.truth()
        reading = node.plant.sensors()
        node.send_sensors(reading)
        node.send_sync()
        command, status = node.wait_reply(count=False)
        if command is not None:
            node.volts = float(command["armature_voltage"])
        if _state(status) in (RUNNING, FAULT):
            node.plant.step(node.volts)
            rec = StepRecord(0, truth, reading, True, node.volts, command, status)
            break
    else:
        run.error = f"START: not running after {HANDSHAKE_STEPS_MAX} steps"
        return
    t0 = time.monotonic()
    over = _observe(run, rec, n_steps)
    k = 1
    silent = 0
    while not over:
        rec = node.lockstep(k, drop=bool(drop[k]) if k < len(drop) else False)
        over = _observe(run, rec, n_steps)
        silent = 0 if rec.command is not None else silent + 1
        if silent >= SILENT_STEPS_MAX:
            run.error = f"the firmware stopped answering at step {k - silent + 1}"
            break
        if progress:
            progress(k)
        k += 1
    run.wall_s = time.monotonic() - t0


def _run_realtime(node: PlantNode, run: Run, n_steps: int, drop, progress) -> None:
    node.send_control("START")
    for _ in range(HANDSHAKE_STEPS_MAX):
        _rt_idle(node, node.period)
        if _state(node.status.last) in (RUNNING, FAULT):
            break
    else:
        run.error = f"START: not running after {HANDSHAKE_STEPS_MAX} ticks"
        return
    t0 = time.monotonic()

    def on_step(rec: StepRecord) -> bool:
        if progress:
            progress(rec.k)
        return _observe(run, rec, n_steps)

    node.realtime(n_steps + AFTER_FAULT_STEPS, on_step, drop)
    run.wall_s = time.monotonic() - t0
