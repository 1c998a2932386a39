"""Judge one SIL run: its signals, the report's numbers and the checks of its scenario.

Every number is taken from the plant's side of the bus: the true tip and lambda-output of the
finite-element plant, the volts the plant received, the frames the plant node saw. The
firmware's own STATUS counters are used only for what only it can know (its deadline misses and
the frames it rejected), and those are cross-checked against what the harness injected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import timegrid
from . import report as rep
from .arm import desired_tip
from .harness import SYNC_WATCHDOG_S, sil_settings
from .run import STATE_NAMES, Run, Scenario, fault_name

__all__ = [
    "DIVERGENCE",
    "SENSOR_TIMEOUT",
    "signals",
    "zero_after_fault",
    "counters",
    "evaluate",
    "EXPECT",
    "diagnosis",
    "passed",
]

DIVERGENCE = fault_name("DIVERGENCE")
SENSOR_TIMEOUT = fault_name("SENSOR_TIMEOUT")
WATCHDOG = fault_name("WATCHDOG")


def signals(run: Run, cfg, y_ref: np.ndarray, correction: np.ndarray | None = None) -> rep.Signals:
    """The per-step log of a run (SI); y_ref is the firmware's lambda-output reference table,
    `correction` its CORRECTION table: the tracked lambda-output is y_ref + correction."""
    T = cfg.loop.sample_period
    rows = []
    nan = float("nan")
    ident = run.scenario.mode == "ident"  # no path to follow: no desired tip or lambda-output
    for r in run.records:
        t = r.k * T
        yd = nan if ident else float(y_ref[min(r.k, len(y_ref) - 1), 0])
        if correction is not None and not ident:
            yd += float(correction[min(r.k, len(correction) - 1), 0])
        s = r.sensors or {}
        rows.append(
            (
                t,
                nan,
                r.truth["tip"],
                yd,
                r.truth["y"],
                nan,
                r.volts,
                r.truth["base"],
                s.get("encoder_counts", nan),
                s.get("root_strain", nan),
                s.get("tip_force", nan),
                s.get("tip_moment", nan),
                float(r.status["state"]) if r.status else nan,
                float(r.status["mode"]) if r.status else nan,
            )
        )
    sig = rep.Signals.from_rows(rows)
    if len(sig) and not ident:
        sig.columns["tip_desired"] = desired_tip(cfg, sig["t"])
    return sig


def _check(name, value, bound, passed) -> rep.Check:
    return rep.Check(name, value, bound, bool(passed))


def zero_after_fault(run: Run, within: int) -> tuple[bool, float]:
    """True when the plant got exactly 0 V from `within` steps after the fault to the end."""
    if run.fault_step is None:
        return False, float("nan")
    after = [r.volts for r in run.records if r.k >= run.fault_step + within]
    worst = max((abs(v) for v in after), default=float("nan"))
    return bool(after) and worst == 0.0, worst


def counters(run: Run) -> dict:
    node = run.node
    assert node is not None
    c = node.counters
    st = node.status
    since_first = (
        {k: st.totals[k] - (int(st.first[k]) if st.first else 0) for k in st.totals}
        if st.first
        else {k: 0 for k in st.totals}
    )
    fw_rejected = {k: v for k, v in since_first.items() if k.startswith("rejected_")}
    first_dm = int(st.first["deadline_misses"]) if st.first else 0
    return {
        "firmware_deadline_misses": st.deadline_misses - first_dm,
        "node_deadline_misses": c.node_deadline_misses,
        "frames_lost": c.commands_missing + c.commands_lost + c.status_missing,
        "commands_late": c.commands_late,
        "rejected_frames": fw_rejected["rejected_dlc"] + fw_rejected["rejected_id"] + fw_rejected["rejected_stale"],
        "rejected_by_firmware": fw_rejected,
        "rejected_by_plant_node": c.garbage_seen,
        "garbage_injected": c.garbage_sent,
        "sensors_dropped": c.sensors_dropped,
        "sync_silence_s": c.sync_silence_s,
        "firmware_send_failures": since_first["send_failures"],
        "status_frames": st.frames,
    }


def evaluate(
    run: Run, cfg, sig: rep.Signals, ctx: dict, nominal: dict | None = None, n_steps: int | None = None
) -> dict:
    """The report of one run. ctx: bus, vm (bool), lambda, lambda0, consistency (name ->
    (value, bound, pass)). nominal: the report of the clean run with the same mode (drop and
    garbage compare with it). n_steps: the steps the task asked for."""
    report = _evaluate(run, cfg, sig, ctx, nominal, n_steps)
    report["checks"] = [c.to_dict() for c in report["checks"]]
    return report


def _first_answer(run) -> float | None:
    """Seconds from the firmware's launch to its first STATUS (the harness's monotonic clock)."""
    node, t0 = run.node, run.firmware_started
    if node is None or t0 is None or node.first_status_t is None:
        return None
    return node.first_status_t - t0


def _evaluate(run, cfg, sig, ctx, nominal, n_steps):
    s = sil_settings(cfg)
    sc = run.scenario
    T = cfg.loop.sample_period
    supply = cfg.motor.supply_voltage
    stroke = abs(cfg.task.stroke)
    metrics = (
        rep.error_metrics(sig)
        if len(sig)
        else {k: None for k in ("rms_tip_error_m", "max_tip_error_m", "rms_lambda_output_error_m", "peak_voltage_V")}
    )
    cnt = counters(run)
    deadline = cnt["firmware_deadline_misses"] + cnt["node_deadline_misses"]
    steps = len(run.records)
    if n_steps is None:
        n_steps = timegrid.steps(cfg.task.end_time, T)
    report = {
        "scenario": sc.name,
        "doc": sc.doc,
        "bus": ctx["bus"],
        "timing": sc.timing,
        "mode": sc.mode,
        "lambda": ctx["lambda"],
        "lambda0": ctx["lambda0"],
        "steps": steps,
        **metrics,
        "deadline_misses": deadline,
        "frames_lost": cnt["frames_lost"],
        "rejected_frames": cnt["rejected_frames"],
        "fault": run.fault,
        "fault_step": run.fault_step,
        "final_state": run.final_state,
        "real_time_factor": (steps * T / run.wall_s) if run.wall_s > 0 else None,
        "wall_s": run.wall_s,
        "counters": cnt,
        "firmware_exit_status": run.firmware_rc,
        "sync_frames": run.node.sync_step if run.node is not None else None,
        "first_answer_s": _first_answer(run),
        "error": run.error,
        "tables": ctx.get("tables"),
        "checks": [],
    }
    report["diagnosis"] = diagnosis(run, sig, T, ctx.get("plant_modes_hz"))
    checks = report["checks"]
    checks.append(_check("runs (hand-shake, firmware alive)", run.error or "ok", "ok", run.error is None))
    for name, (value, bound, ok) in ctx.get("consistency", {}).items():
        checks.append(_check(name, value, bound, ok))
    if run.error is not None or steps == 0:
        return report
    j = _Judge(
        run=run,
        sc=sc,
        s=s,
        T=T,
        supply=supply,
        stroke=stroke,
        metrics=metrics,
        cnt=cnt,
        deadline=deadline,
        sig=sig,
        ctx=ctx,
        nominal=nominal,
        report=report,
    )
    j.clean = [
        _check("no fault", run.fault, None, run.fault is None),
        _check("no missed deadline", deadline, 0, deadline == 0),
        _check("no frame lost", cnt["frames_lost"], 0, cnt["frames_lost"] == 0),
        _check(
            "peak voltage within the supply (V)", metrics["peak_voltage_V"], supply, metrics["peak_voltage_V"] <= supply
        ),
        _check("task completed (steps)", steps, n_steps, steps >= n_steps),
    ]
    judge = EXPECT.get(sc.expect)
    if judge is not None:
        checks += judge(j)
    return report


@dataclass
class _Judge:
    """What every scenario's checks may look at (one run, its settings and its report)."""

    run: Run
    sc: Scenario
    s: dict  # the [sil] settings
    T: float
    supply: float
    stroke: float  # |task.stroke|, m
    metrics: dict
    cnt: dict
    deadline: int
    sig: rep.Signals
    ctx: dict
    nominal: dict | None
    report: dict
    clean: list = field(default_factory=list)  # the checks of a clean run


def _nominal(j: _Judge) -> list:
    out = list(j.clean)
    if j.sc.mode == j.s["mode"]:
        rms_tip, bound_tip = j.metrics["rms_tip_error_m"], j.s["tip_rms_bound"] * j.stroke
        out.append(_check("RMS tip error (m)", rms_tip, bound_tip, rms_tip <= bound_tip))
    return out


def _divergence(j: _Judge) -> list:
    # The run must end in the supervisor's fault at 0 V, not sit at the supply; how many
    # steps the drive spent at the supply on the way is reported beside.
    run = j.run
    zero, worst = zero_after_fault(run, j.s["fault_zero_steps"])
    j.report["saturated_steps_before_fault"] = sum(
        1 for r in run.records if (run.fault_step is None or r.k < run.fault_step) and abs(r.volts) >= j.supply
    )
    return [
        _check("divergence fault", run.fault, DIVERGENCE, run.fault == DIVERGENCE),
        _check(
            "fault within steps",
            run.fault_step,
            j.s["divergence_steps_max"],
            run.fault_step is not None and run.fault_step <= j.s["divergence_steps_max"],
        ),
        _check("ends at 0 V, not at the supply (max |V| after the fault)", worst, 0.0, zero),
    ]


def _drop(j: _Judge) -> list:
    run, nominal = j.run, j.nominal
    if nominal is None or nominal.get("rms_tip_error_m") is None:
        return [_check("nominal run for comparison", None, "present", False)]
    if run.fault is None:
        rms_tip = j.metrics["rms_tip_error_m"]
        bound = j.s["drop_error_factor"] * nominal["rms_tip_error_m"]
        return [c for c in j.clean if c.name != "no frame lost"] + [
            _check("RMS tip error within factor x nominal (m)", rms_tip, bound, rms_tip <= bound)
        ]
    zero, worst = zero_after_fault(run, j.s["fault_zero_steps"])
    return [
        _check("clean sensor-timeout fault", run.fault, SENSOR_TIMEOUT, run.fault == SENSOR_TIMEOUT),
        _check("0 V after the fault (max |V|)", worst, 0.0, zero),
    ]


def _stop(j: _Judge) -> list:
    run = j.run
    zero, worst = zero_after_fault(run, j.s["fault_zero_steps"])
    stop = j.sc.faults.stop_at_step
    late = (run.fault_step - stop) * j.T if run.fault_step is not None and stop is not None else None
    return [
        _check("sensor-timeout fault", run.fault, SENSOR_TIMEOUT, run.fault == SENSOR_TIMEOUT),
        _check(
            "fault after the stop within (s)",
            late,
            j.s["stop_fault_time"],
            late is not None and 0 <= late <= j.s["stop_fault_time"],
        ),
        _check("0 V after the fault (max |V|)", worst, 0.0, zero),
    ]


def _ident(j: _Judge) -> list:
    """The IDENT run: clean, the whole schedule run out (the last step reports done), the
    carriage within ident.travel_max of its start."""
    base = j.sig["base"]
    travel = float(np.max(np.abs(base - base[0]))) if len(base) else float("nan")
    bound = j.ctx.get("ident_travel_max", float("nan"))
    last = j.run.records[-1].status if j.run.records else None
    state = STATE_NAMES.get(int(last["state"])) if last is not None else None
    j.report["ident_travel_m"] = travel
    return [
        *j.clean,
        _check("the schedule ran out (last step's state)", state, "DONE", state == "DONE"),
        _check("carriage within ident.travel_max of its start (m)", travel, bound, travel <= bound),
    ]


def _nosync(j: _Judge) -> list:
    return _nosync_checks(j.run, j.sc)


def _nosync_checks(run: Run, sc: Scenario) -> list:
    """SYNCs stop while running: no step runs, so only the firmware's watchdog can answer, with
    the fault and a 0 V COMMAND, between its bound and 1.1 x it (its timer ticks every tenth)
    after the last SYNC; 0 V from then on (the node sends SYNC again once it saw the fault)."""
    zero, worst = zero_after_fault(run, 0)
    silence = run.node.counters.sync_silence_s if run.node is not None else None
    lo, hi = SYNC_WATCHDOG_S, 1.1 * SYNC_WATCHDOG_S + 0.02  # + 20 ms: the node's own latency
    return [
        _check("watchdog fault", run.fault, WATCHDOG, run.fault == WATCHDOG),
        _check(
            "at the first step without SYNC",
            run.fault_step,
            sc.faults.sync_stop_at_step,
            run.fault_step == sc.faults.sync_stop_at_step,
        ),
        _check("last SYNC to the fault (s)", silence, f"[{lo:g}, {hi:g}]", silence is not None and lo <= silence <= hi),
        _check("0 V from the fault on (max |V|)", worst, 0.0, zero),
    ]


def _garbage(j: _Judge) -> list:
    cnt, nominal = j.cnt, j.nominal
    inj = cnt["garbage_injected"]
    fw = cnt["rejected_by_firmware"]
    out = list(j.clean) + [
        _check("garbage injected", inj, "> 0", inj > 0),
        _check(
            "firmware rejected every garbage frame",
            fw["rejected_dlc"] + fw["rejected_id"],
            inj,
            fw["rejected_dlc"] + fw["rejected_id"] == inj,
        ),
        _check(
            "plant node rejected every garbage frame",
            cnt["rejected_by_plant_node"],
            inj,
            cnt["rejected_by_plant_node"] == inj,
        ),
    ]
    if nominal is not None and nominal.get("_volts") is not None:
        ref = np.asarray(nominal["_volts"])
        mine = j.sig["volts"]
        n = min(len(ref), len(mine))
        diff = float(np.max(np.abs(ref[:n] - mine[:n]))) if n else float("nan")
        out.append(
            _check(
                "output unchanged vs the clean run (max |dV|)", diff, 0.0, n == len(ref) == len(mine) and diff == 0.0
            )
        )
    else:
        out.append(_check("clean run for comparison", None, "present", False))
    return out


def _late(j: _Judge) -> list:
    # Lockstep: the firmware's boot time must not show in the run (plant reset and noise
    # re-seeded at ARM, observer seeded from the reading sent after the reset).
    nominal, sig = j.nominal, j.sig
    out = list(j.clean)
    if nominal is not None and nominal.get("_volts") is not None:
        same = all(
            len(nominal[k]) == len(sig[c]) and np.array_equal(nominal[k], sig[c])
            for k, c in (("_volts", "volts"), ("_tip", "tip"))
        )
        out.append(_check("volts and tip bit-identical to the clean run", same, True, same))
        # the firmware's start-up time varies (the first start in a VM boot pages its binary
        # in from 9p), so the proof of the delay is the time to its first answer itself
        first = j.report["first_answer_s"]
        out.append(
            _check(
                "firmware really started later (s from its launch to its first STATUS)",
                first,
                f">= {j.sc.firmware_delay_s:g}",
                first is not None and first >= j.sc.firmware_delay_s,
            )
        )
    else:
        out.append(_check("clean run for comparison", None, "present", False))
    return out


def _realtime(j: _Judge) -> list:
    # Deadline misses are judged on a native bus; in a VM they are reported, not judged. The
    # other clean checks hold on the icount clock (a deterministic 1 GIPS machine); on the
    # host's clock nothing about timing is judged.
    frac = j.deadline / max(len(j.run.records), 1)
    vm_run = j.ctx.get("vm", False)
    out = [
        _check(
            "deadline misses per step" + (" (VM: reported, not judged)" if vm_run else ""),
            frac,
            j.s["realtime_miss_fraction"],
            frac <= j.s["realtime_miss_fraction"] or vm_run,
        )
    ]
    if not vm_run or j.s["vm_clock"] == "icount":
        out += [c for c in j.clean if c.name not in ("no missed deadline", "no frame lost")]
    return out


def _mismatch_ff(j: _Judge) -> list:
    # Feed-forward alone on the mismatch arm: the comparison, so only that it ran the task or
    # ended in a fault (it may miss the bound, or fault: that is what the loop is for).
    done = next(c for c in j.clean if c.name == "task completed (steps)")
    ok = done.passed or j.run.fault is not None
    return [_check("task completed or ended in a fault (steps)", done.value, done.bound, ok)]


def _mismatch(j: _Judge) -> list:
    out = list(j.clean)
    rms_tip, bound_tip = j.metrics["rms_tip_error_m"], j.s["tip_rms_bound"] * j.stroke
    out.append(_check("RMS tip error (m)", rms_tip, bound_tip, rms_tip <= bound_tip))
    ff = j.nominal
    if ff is None or ff.get("rms_tip_error_m") is None:
        return out + [_check("feed-forward run on the same arm for comparison", None, "present", False)]
    # a feed-forward run that faulted is beaten by one that did not; else the RMS decides
    beats = (ff.get("fault") is not None and j.run.fault is None) or rms_tip < ff["rms_tip_error_m"]
    out.append(_check("RMS tip error below feed-forward's on the same arm (m)", rms_tip, ff["rms_tip_error_m"], beats))
    return out


# The checks of each kind of scenario (Scenario.expect), beside the ones every run gets.
EXPECT = {
    "nominal": _nominal,
    "divergence": _divergence,
    "drop": _drop,
    "stop": _stop,
    "nosync": _nosync,
    "garbage": _garbage,
    "late": _late,
    "realtime": _realtime,
    "ident": _ident,
    "mismatch-ff": _mismatch_ff,
    "mismatch": _mismatch,
}


def diagnosis(run: Run, sig: rep.Signals, T: float, plant_modes_hz=None, window_s: float = 0.3) -> dict:
    """What the volts did before a fault: the dominant frequency of the command over the last
    `window_s` (Hann window, mean removed), beside the FE plant's natural frequencies, so that
    a loop that excites a plant mode is named at once."""
    out: dict[str, Any] = {
        "plant_modes_hz": list(plant_modes_hz) if plant_modes_hz is not None else None,
        "oscillation_hz": None,
    }
    if run.fault_step is None or not len(sig):
        return out
    n = int(round(window_s / T))
    v = sig["volts"][max(0, run.fault_step - n) : run.fault_step]
    if len(v) < 16:
        return out
    v = (v - v.mean()) * np.hanning(len(v))
    spec = np.abs(np.fft.rfft(v))
    f = np.fft.rfftfreq(len(v), T)
    out["oscillation_hz"] = float(f[1 + np.argmax(spec[1:])])
    return out


def passed(report: dict) -> bool:
    return all(c["pass"] for c in report["checks"])
