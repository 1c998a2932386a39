"""`flexarm sil --bus lockstep`: the scenarios in this process, no CAN, no VM, no firmware build.

The firmware is the compiled core with the in-process lockstep port (`build/firmware/
libflexarm-lockstep.so`, `make -C firmware lib`, loaded by `lockstep.Core`), booted on the
config's tables as `flexarm tables` encodes them (`commands.tables.generate`, in this process;
one set per lambda a run needs). The rest is the bus path's own code: the Python plant node
(`plant_node.PlantNode`, the reference plant `SilArm` of the truth arm), the harness's hand-shake
and lockstep run (`harness._handshake`, `harness._run_lockstep`), the checks (`checks.evaluate`)
and the reports. Only the bus is replaced: `CoreBus` hands every frame the node sends to the core,
runs the core's step on a fresh SYNC, queues the core's answer for the node and logs every frame
in candump's format, stamped with the bus clock (one period per SYNC).

What cannot run here is refused (`REFUSED`): the scenarios whose checks are about the bus, the
processes or the wall clock. A dh_arm config's runs are serial.execute_in_process (the serial
controller's port in the same library).
"""

from __future__ import annotations

import collections
import time
from dataclasses import replace
from pathlib import Path
from typing import cast

import can
import numpy as np

from .. import codegen, config
from . import checks, harness, lockstep
from . import report as rep
from .arm import SilArm
from .plant_node import PlantNode
from .run import STATE_NAMES, Run, Scenario, state_code

__all__ = ["BUS", "REFUSED", "IN_PROCESS", "CoreBus", "refusal", "stored", "run_one", "execute"]

BUS = "lockstep"  # the --bus value

# Scenarios whose checks need what only a bus and processes have, and why.
REFUSED = {
    "garbage": "its frames come from a third socket and are judged by what the Linux port's socket and the node reject",
    "realtime": "it runs on the wall clock",
    "nosync": "its fault comes from the Linux port's watchdog timer on the wall clock",
    "late": "it starts the firmware process late",
}


def refusal(name: str) -> str | None:
    """Why scenario `name` (NAME or NAME@node) cannot run on the lockstep bus, or None."""
    base, _, node = name.partition("@")
    if base in REFUSED:
        return f"--bus {BUS}: scenario {base!r} needs a CAN bus ({REFUSED[base]})"
    if node:
        return f"--bus {BUS}: {name!r}: the in-process runs use the Python reference plant (no @node)"
    return None


# The acceptance runs that do run here (harness.scenarios: every one but REFUSED's).
IN_PROCESS = ("both", "ff", "loop", "unstable", "drop", "stop", "ident", "mismatch-ff", "mismatch")


class CoreBus:
    """A python-can bus as the plant node uses it (send, recv, shutdown) with the core behind it."""

    def __init__(self, core: lockstep.Core, period_s: float):
        self.core = core
        self.period = float(period_s)
        self.queue: collections.deque = collections.deque()
        self.log: list[str] = []
        self.syncs = 0

    def _log(self, can_id: int, data: bytes) -> None:
        self.log.append(lockstep.candump_line(self.syncs * self.period, can_id, data))

    def send(self, msg: can.Message, timeout=None) -> None:
        data = bytes(msg.data)
        self._log(msg.arbitration_id, data)
        if self.core.frame(msg.arbitration_id, data):
            for can_id, out in self.core.step():
                self._log(can_id, out)
                self.queue.append(can.Message(arbitration_id=can_id, data=out, is_extended_id=False))
            self.syncs += 1

    def recv(self, timeout=None) -> can.Message | None:
        return self.queue.popleft() if self.queue else None

    def shutdown(self) -> None:
        pass


def stored(e: codegen.Encoded) -> np.ndarray:
    """A table as the firmware stores it, (rows, cols) in SI units."""
    if e.format == codegen.FORMATS["f32"]:
        vals = np.asarray(e.raw, np.float32).astype(float)
    else:
        vals = float(np.float32(e.scale)) * np.asarray(e.raw, float) / codegen.Q15_ONE
    return vals.reshape(e.rows, e.cols)


def tables_for(cfg, lam: float) -> tuple:
    """(config at `lam`, its encoded tables) as `flexarm tables` makes them, in this process."""
    from ..commands.tables import check_firmware_model, generate
    from .runner import config_for_lambda

    cfg_l = cfg
    if abs(lam - cfg.loop["lambda"]) > 0:  # (the config's own model is checked before any run)
        cfg_l = config.validate(config_for_lambda(cfg, lam), cfg.path)
        check_firmware_model(cfg_l)
    encs, _ = generate(cfg_l)
    return cfg_l, encs


def run_one(sc: Scenario, cfg, encs, plant: SilArm, duration: float | None = None) -> tuple[Run, str]:
    """One scenario on the core booted on `encs`, with the Python node on `plant`, as
    harness.run_scenario runs it on a bus. Returns the run and its frames.log text."""
    s = harness.sil_settings(cfg)
    period = cfg.loop.sample_period
    lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
    n_steps = harness.scenario_steps(cfg, sc, duration)
    core = lockstep.Core(encs)
    if core.reason != "none":
        raise RuntimeError(f"the firmware refused the tables: {core.reason}")
    if sc.mode == "ident":
        plant.clear_loads()
    from .codec import Codec

    bus = CoreBus(core, period)
    node = PlantNode(
        cast(can.BusABC, bus),  # what the node calls of a bus: send, recv, shutdown
        plant,
        Codec(strain_per_unit=plant.strain_per_unit),
        period,
        lam,
        sc.faults,
        s["command_timeout"],
    )
    run = Run(sc)
    run.node = node
    run.firmware_started = time.monotonic()
    drop = np.random.default_rng(sc.faults.seed).random(n_steps) < sc.faults.drop_sensor_fraction
    run.error = harness._handshake(node, sc.mode, lambda: node.lockstep(-1, advance=False))
    if run.error is None:
        harness._run_lockstep(node, run, n_steps, drop, None)
    node.send_control("STOP")
    node.lockstep(-1, advance=False)
    run.heartbeat = node.heartbeat
    code = state_code(node.status.last)
    run.final_state = STATE_NAMES.get(code) if code is not None else None
    return run, "".join(line + "\n" for line in bus.log)


def _consistency(cfg, encs, model: dict, heartbeat: dict | None) -> dict:
    """runner._consistency with the tables' hash from the encoded set."""
    from .runner import consistency

    return consistency(cfg, encs[0].config_hash, model, heartbeat)


def execute(cfg, names: list[str], out: Path, custom=None, duration=None, truth=None, echo=print) -> int:
    """Run the scenarios `names` (or the one `custom` run) in process; write one folder per run
    and the top-level report.json and summary.txt into `out` (runner.execute's layout). 0 when
    every check holds, else 1."""
    main_mode = harness.sil_settings(cfg)["mode"]
    all_sc = harness.scenarios(cfg)
    if custom is not None:
        chosen = [
            Scenario("run", custom["mode"], "lockstep", custom.get("lam"), doc="one run as asked on the command line")
        ]
    else:
        chosen = [all_sc[n] for n in names]
    bus = f"{BUS} (in-process: the firmware core's shared library, the Python plant node, no CAN)"
    echo(f"sil: bus {bus}")
    builds: dict[float, tuple] = {}
    reports: list[dict] = []
    nominal: dict[str, dict] = {}
    for sc in chosen:
        lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
        if lam not in builds:
            builds[lam] = tables_for(cfg, lam)
        cfg_s, encs = builds[lam]
        by_name = {e.table.name: e for e in encs}
        model = codegen.unpack_model(stored(by_name["model"])[:, 0])
        y_ref, correction = stored(by_name["y_ref"]), stored(by_name["correction"])
        plant = SilArm(config.truth_config(cfg_s, {**(truth or {}), **dict(sc.truth)}), lam)
        if custom is not None and lam > model["lambda0"] > 0:
            sc = replace(sc, expect="divergence")
        echo(f"sil: start {sc.name}")
        t0 = time.monotonic()
        run, frames = run_one(sc, cfg_s, encs, plant, duration)
        sig = checks.signals(run, cfg_s, y_ref, correction)
        ctx = {
            "bus": bus,
            "vm": False,
            "lambda": lam,
            "lambda0": float(model["lambda0"]),
            "plant_modes_hz": plant.modes_hz(4),
            "consistency": _consistency(cfg_s, encs, model, run.heartbeat),
            "ident_travel_max": float(model["ident_travel_max"]),
        }
        nom = nominal.get(sc.mode) if sc.expect in ("drop", "garbage", "late") else None
        if sc.expect == "mismatch":
            nom = nominal.get("mismatch-ff")
        r = checks.evaluate(run, cfg_s, sig, ctx, nom, harness.scenario_steps(cfg_s, sc, duration))
        r["files"] = {"signals": "signals.csv", "frames": "frames.log", "plot": "plot.png"}
        r["sample_period_s"] = cfg_s.loop.sample_period
        r["plant_node"] = "python"
        r["truth"] = dict(plant.cfg.overrides)
        r["rig_effects"] = plant.effects.active()
        d = out / sc.name
        d.mkdir(parents=True, exist_ok=True)
        (d / "signals.csv").write_text(sig.to_csv())
        (d / "frames.log").write_text(frames)
        rep.write_json(d / "report.json", r)
        if sc.expect == "nominal" and sc.mode not in nominal:
            nominal[sc.mode] = {**r, "_volts": sig["volts"].copy() if len(sig) else None}
        if sc.expect == "mismatch-ff":
            nominal["mismatch-ff"] = r
        reports.append(r)
        ok = checks.passed(r)
        echo(
            f"sil: {sc.name}: {'pass' if ok else 'FAIL'} ({len(run.records)} steps, "
            f"{time.monotonic() - t0:.1f} s)"
            + ("" if ok else "; failed: " + ", ".join(c["name"] for c in r["checks"] if not c["pass"]))
        )
    from .runner import write_top

    return write_top(out, reports, main_mode, truth, echo)
