"""What one SIL run is and what it collects: the scenario, the run record, when a run is over,
and the firmware's state, fault and mode codes.

The names and codes come from the DBC's value tables (STATUS.state, STATUS.fault,
CONTROL.control_mode), resolved at import: a name the DBC does not have fails here, as a code
the generated C codec does not have fails the firmware's build. Shared by the harness (the
Python plant node) and fast_node (the C plant node), so neither imports the other's internals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import protocol
from .plant_node import Faults, PlantNode, StepRecord

__all__ = [
    "Scenario",
    "Run",
    "observe",
    "state_code",
    "STATE_NAMES",
    "FAULT_NAMES",
    "MODE_NAMES",
    "MODE_IDS",
    "IDLE",
    "ARMED",
    "RUNNING",
    "DONE",
    "FAULT",
    "fault_name",
    "HANDSHAKE_STEPS_MAX",
    "AFTER_FAULT_STEPS",
    "SILENT_STEPS_MAX",
]

STATE_NAMES: dict[int, str] = protocol.choices("STATUS", "state")
FAULT_NAMES: dict[int, str | None] = {
    k: None if v == "NONE" else v for k, v in protocol.choices("STATUS", "fault").items()
}
# The scenarios' short mode names and the DBC's names for them.
MODE_NAMES = {"ff": "FEEDFORWARD", "loop": "LOOP", "both": "BOTH", "ident": "IDENT"}
MODE_IDS = {short: protocol.code("CONTROL", "control_mode", name) for short, name in MODE_NAMES.items()}
IDLE, ARMED, RUNNING, DONE, FAULT = (
    protocol.code("STATUS", "state", name) for name in ("IDLE", "ARMED", "RUNNING", "DONE", "FAULT")
)

HANDSHAKE_STEPS_MAX = 300  # steps allowed for each of boot -> idle, set mode, arm, start
AFTER_FAULT_STEPS = 20  # steps still run after a fault, to see that 0 V holds
SILENT_STEPS_MAX = 20  # lockstep: consecutive steps without a COMMAND end the run


def fault_name(name: str) -> str:
    """`name` itself, once checked against the DBC's STATUS.fault value table."""
    protocol.code("STATUS", "fault", name)
    return name


@dataclass(frozen=True)
class Scenario:
    """One SIL run. `expect` names the set of checks the run is judged by."""

    name: str
    mode: str = "both"  # ff | loop | both | ident
    timing: str = "lockstep"  # lockstep | realtime
    lam: float | None = None  # None: the config's loop.lambda
    faults: Faults = field(default_factory=Faults)
    expect: str = "nominal"  # nominal | divergence | drop | stop | garbage | realtime | late
    # | nosync | mismatch | mismatch-ff
    doc: str = ""
    # the arm this run's plant is, beside the plan's truth: (dotted truth field, value) pairs
    truth: tuple = ()
    firmware_delay_s: float = 0.0  # the firmware process starts this long after the plant node


@dataclass
class Run:
    """What the harness collected in one scenario."""

    scenario: Scenario
    records: list = field(default_factory=list)  # StepRecord per running step
    fault: str | None = None
    fault_step: int | None = None
    final_state: str | None = None
    wall_s: float = 0.0
    error: str | None = None  # hand-shake or process failure, None when clean
    firmware_rc: int | None = None
    node: PlantNode | None = None
    heartbeat: dict | None = None
    plant_node: str = "python"  # which node ran the task: "python" or "c" (fast_node)
    firmware_started: float | None = None  # time.monotonic() at the firmware's launch


def state_code(st) -> int | None:
    """The state code of a decoded STATUS (None when there is none yet)."""
    return int(st["state"]) if st is not None else None


def observe(run: Run, rec: StepRecord, n_steps: int) -> bool:
    """Keep the record; note a fault; True when the run is over."""
    run.records.append(rec)
    st = rec.status
    if st is not None and state_code(st) == FAULT and run.fault_step is None:
        run.fault = FAULT_NAMES.get(int(st["fault"]), f"code {int(st['fault'])}")
        run.fault_step = rec.k
    if run.fault_step is not None:
        return rec.k - run.fault_step >= AFTER_FAULT_STEPS
    return rec.k >= n_steps - 1
