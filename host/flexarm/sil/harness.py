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

import contextlib
import gc
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import RACK_ARM, check_table
from ..timegrid import steps
from . import bus as sbus
from . import fast_node
from .codec import Codec
from .plant_node import Faults, PlantNode, StepRecord, open_node
from .run import (
    AFTER_FAULT_STEPS,
    ARMED,
    FAULT,
    FAULT_NAMES,
    HANDSHAKE_STEPS_MAX,
    IDLE,
    MODE_IDS,
    MODE_NAMES,
    RUNNING,
    SILENT_STEPS_MAX,
    STATE_NAMES,
    Run,
    Scenario,
    observe,
    state_code,
)

__all__ = [
    "REPEAT_EVERY",
    "HANDSHAKE_WALL_S",
    "LATE_START_S",
    "MAIN_SCENARIOS",
    "MISMATCH_FACTORS",
    "MISMATCH_VALUES",
    "mismatch_truth",
    "sil_settings",
    "scenarios",
    "Firmware",
    "FirmwareProcess",
    "task_steps",
    "without_collector",
    "IDENT_TAIL_STEPS",
    "scenario_steps",
    "run_scenario",
]

REPEAT_EVERY = 25  # a request the firmware has not acted on is sent again
HANDSHAKE_WALL_S = 60.0  # wall time allowed for the whole hand-shake
SYNC_WATCHDOG_S = 0.1  # flexarm-linux's watchdog bound in lockstep (WATCHDOG_LOCKSTEP_US)
LATE_START_S = 2.0  # "late": firmware started after the node (lockstep must not care);
# longer than a normal start-up in the VM (0.2-1.5 s), so that its
# first answer tells a delayed start from a slow one


MAIN_SCENARIOS = ("both", "ff", "loop")

# The mismatch scenario's truth arm: the design's tables and firmware against an arm
# with 20 % more payload, an 8 % weaker motor constant, 0.2 N of Coulomb friction on the carriage
# and the SENSORS reading one step late. Factors of the design's values, absolute for the rig's.
MISMATCH_FACTORS = {"payload.mass": 1.2, "motor.torque_constant": 0.92}
MISMATCH_VALUES = {"rig.coulomb_friction": 0.2, "rig.latency_steps": 1}


def mismatch_truth(cfg) -> tuple:
    """The mismatch scenario's truth fields of the design `cfg`, as (name, value) pairs."""
    out = {}
    for name, f in MISMATCH_FACTORS.items():
        sec, key = name.split(".")
        out[name] = float(cfg[sec][key]) * f
    return tuple(sorted({**out, **MISMATCH_VALUES}.items()))


def sil_settings(cfg) -> dict:
    """The [sil] section with its defaults filled in (the section is optional)."""
    section = next(s for s in RACK_ARM.sections if s.name == "sil")
    given = cfg.sil.to_dict() if "sil" in cfg else {}
    return check_table("sil", section, given)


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
        Scenario(
            "unstable",
            main,
            lam=s["unstable_lambda"],
            expect="divergence",
            doc="lambda above lambda0 (allow_unstable): divergence fault and 0 V, not saturation",
        ),
        Scenario(
            "drop",
            main,
            faults=Faults(drop_sensor_fraction=s["drop_fraction"], seed=seed + 101),
            expect="drop",
            doc="a fraction of the SENSORS frames dropped",
        ),
        Scenario(
            "stop",
            main,
            faults=Faults(stop_at_step=stop_step, seed=seed),
            expect="stop",
            doc="the plant stops mid-run (no sensors, SYNC goes on): sensor-timeout fault and 0 V",
        ),
        Scenario(
            "garbage",
            main,
            faults=Faults(garbage_per_step=s["garbage_per_step"], seed=seed + 202),
            expect="garbage",
            doc="invalid frames on the bus: rejected and counted, output unchanged",
        ),
        Scenario(
            "realtime",
            main,
            timing="realtime",
            expect="realtime",
            doc="the default task on the wall clock at the loop rate",
        ),
        Scenario(
            "nosync",
            main,
            faults=Faults(sync_stop_at_step=stop_step, seed=seed),
            expect="nosync",
            doc="the SYNC frames stop mid-run (sensors go on): watchdog fault and 0 V within its bound",
        ),
        Scenario(
            "ident",
            "ident",
            expect="ident",
            doc="the identification run (IDENT: multisine, pause, friction ramp) with the tip free; "
            "flexarm identify reads its frames.log",
        ),
        Scenario(
            "late",
            main,
            expect="late",
            firmware_delay_s=LATE_START_S,
            doc=f"firmware started {LATE_START_S} s after the plant node: the same signals as the clean run",
        ),
        Scenario(
            "mismatch-ff",
            "ff",
            expect="mismatch-ff",
            truth=mismatch_truth(cfg),
            doc="feed-forward alone against the mismatch arm (+20 % payload, -8 % K_tau, 0.2 N friction, "
            "1 step of latency): the comparison for mismatch",
        ),
        Scenario(
            "mismatch",
            main,
            expect="mismatch",
            truth=mismatch_truth(cfg),
            doc="the main mode against the mismatch arm: within the bound, and a smaller RMS tip error than "
            "feed-forward alone",
        ),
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
    realtime_args: tuple[str, ...] = ()  # appended for runs on the firmware's own clock

    def command(self, iface: str, timing: str) -> list[str]:
        """flexarm-linux steps on SYNC with --lockstep, else on its own clock."""
        return [*self.argv, "--iface", iface] + (["--lockstep"] if timing == "lockstep" else list(self.realtime_args))

    def start(self, iface: str, timing: str, log_path: Path, delay_s: float = 0.0) -> FirmwareProcess:
        """The process; with `delay_s` it sleeps that long first (the node is already stepping)."""
        cmd = self.command(iface, timing)
        if delay_s > 0:
            cmd = ["sh", "-c", f'sleep {delay_s:g} && exec "$0" "$@"', *cmd]
        return FirmwareProcess(cmd, log_path)


class FirmwareProcess:
    def __init__(self, argv: list[str], log_path: Path):
        # open for the firmware process's whole life (closed in stop())
        self._log = open(log_path, "wb")  # noqa: SIM115
        self.started = time.monotonic()  # the launch (any start delay comes after it)
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT)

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
            if st is not None and state_code(st) == FAULT:
                return f"{request or 'boot'}: firmware in FAULT ({FAULT_NAMES.get(int(st['fault']))})"
            if want(st):
                return None
        code = state_code(node.status.last)
        last = STATE_NAMES.get(code, "no STATUS") if code is not None else "no STATUS"
        return f"{request or 'boot'}: not done after {HANDSHAKE_STEPS_MAX} steps (firmware state {last})"

    def arm():
        # The observer runs from ARM on: reset the plant (at rest, noise re-seeded) here, so
        # that what the firmware sees does not depend on how long it took to boot. The firmware
        # seeds its observer at ARM from the latest SENSORS frame (encoder, wrist loads), so one
        # step first sends a reading of the re-seeded generator: without it, the reading drawn
        # before the reset (its noise depends on the boot time) leaked into the run.
        node.plant.reset()
        step()
        return until(lambda st: state_code(st) == ARMED, "ARM")

    return (
        until(lambda st: state_code(st) == IDLE)
        or until(lambda st: state_code(st) == IDLE and int(st["mode"]) == MODE_IDS[mode], "SET_MODE", MODE_NAMES[mode])
        or arm()
    )


def task_steps(cfg, duration: float | None = None) -> int:
    """Control steps of the task (or of its first `duration` seconds)."""
    end = cfg.task.end_time if duration is None else min(duration, cfg.task.end_time)
    return steps(end, cfg.loop.sample_period)


IDENT_TAIL_STEPS = 20  # the IDENT run goes on this long after its schedule (done: the hold alone)


def scenario_steps(cfg, sc: Scenario, duration: float | None = None) -> int:
    """Steps a scenario runs: the task's, or the IDENT schedule's and a short tail."""
    if sc.mode == "ident":
        from ..ident import excitation

        n = excitation.schedule(cfg).end_step + IDENT_TAIL_STEPS
        return n if duration is None else min(n, steps(duration, cfg.loop.sample_period))
    return task_steps(cfg, duration)


def run_scenario(
    sc: Scenario,
    cfg,
    fw,
    iface: str,
    plant,
    out_dir: Path,
    duration: float | None = None,
    progress=None,
    plant_node: tuple | None = None,
    echo=None,
) -> Run:
    """Run one scenario on `iface` with `plant`; frames to out_dir/frames.log, firmware output
    to out_dir/firmware.log. `fw.start(iface, timing, log_path)` starts the firmware.

    `plant_node`: the C node's command (argv, `fast_node`); when given and the scenario is one it
    runs, the Python node does the hand-shake and the C node the task. `echo(text)` is told
    "loop-begin" and "loop-end" around the task's steps (the VM's host marks its wall time)."""
    s = sil_settings(cfg)
    period = cfg.loop.sample_period
    n_steps = scenario_steps(cfg, sc, duration)
    lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
    if sc.mode == "ident":
        plant.clear_loads()  # the identification runs with the tip free
    codec = Codec(strain_per_unit=plant.strain_per_unit)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = Run(sc)
    use_c = plant_node is not None and fast_node.eligible(sc)
    drop = np.random.default_rng(sc.faults.seed).random(n_steps) < sc.faults.drop_sensor_fraction
    logger = sbus.logger(iface, out_dir / "frames.log")
    node = open_node(iface, plant, codec, period, lam, sc.faults, s["command_timeout"])
    run.node = node
    firmware = (
        fw.start(iface, sc.timing, out_dir / "firmware.log", sc.firmware_delay_s)
        if sc.firmware_delay_s
        else fw.start(iface, sc.timing, out_dir / "firmware.log")
    )
    run.firmware_started = getattr(firmware, "started", None)
    say = echo or (lambda text: None)
    handed_over = False
    finish_c = None
    try:
        alive = getattr(firmware, "alive", lambda: True)
        # from before the hand-shake: a collection once the firmware is armed on its own clock
        # would starve it of SENSORS frames (its sensor timeout is 5 steps)
        with without_collector():
            if sc.timing == "lockstep":
                run.error = _handshake(node, sc.mode, lambda: node.lockstep(-1, advance=False), alive)
                if run.error is None and use_c:
                    handed_over = True
                    run.plant_node = "c"
                    finish_c = fast_node.run_lockstep(plant_node, iface, node, run, n_steps, drop, out_dir, logger, say)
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
        if not handed_over:  # the C node ends its run with the same two steps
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
    code = state_code(node.status.last)
    run.final_state = STATE_NAMES.get(code) if code is not None else None
    return run


@contextlib.contextmanager
def without_collector():
    """A run on the Python node without Python's cyclic garbage collector: one of its full
    collections over the node's objects stalls the node for tens of milliseconds, and in the
    emulated VM up to the firmware's 100 ms lockstep watchdog (seen: a WATCHDOG fault in the
    garbage scenario). Collected and frozen first (before the firmware is armed), the run
    allocates only what reference counting frees; collected again after it."""
    was = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was:
            gc.enable()
        gc.collect()


def _rt_idle(node: PlantNode, period: float) -> None:
    """A real-time hand-shake tick: the plant at rest sends sensors; wait one period."""
    node.send_sensors(node.plant.sensors())
    time.sleep(period)
    node.drain()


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
        if state_code(status) in (RUNNING, FAULT):
            node.plant.step(node.volts)
            rec = StepRecord(0, truth, reading, True, node.volts, command, status)
            break
    else:
        run.error = f"START: not running after {HANDSHAKE_STEPS_MAX} steps"
        return
    t0 = time.monotonic()
    over = observe(run, rec, n_steps)
    k = 1
    silent = 0
    while not over:
        rec = node.lockstep(k, drop=bool(drop[k]) if k < len(drop) else False)
        over = observe(run, rec, n_steps)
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
        if state_code(node.status.last) in (RUNNING, FAULT):
            break
    else:
        run.error = f"START: not running after {HANDSHAKE_STEPS_MAX} ticks"
        return
    t0 = time.monotonic()

    def on_step(rec: StepRecord) -> bool:
        if progress:
            progress(rec.k)
        return observe(run, rec, n_steps)

    node.realtime(n_steps + AFTER_FAULT_STEPS, on_step, drop)
    run.wall_s = time.monotonic() - t0
