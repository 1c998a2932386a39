"""The Monte Carlo campaign of `flexarm robust` on Dask distributed, resumable, results on disk.

A *point* is one truth arm (a vector u of the unit cube, `sample.values_of` gives its values);
one task runs it in every mode asked (`evaluate`: the design's firmware core and tables against
the C plant of that arm, `runner.run_arm`). Phases, in order:

1. Monte Carlo: `samples` points drawn independently (sample i from a generator of (seed, i));
2. worst-case search: the 2^d corners of the box (when `corners`) and a Latin hypercube of `lhs`
   points, then `refine_rounds` rounds of a local pattern search from the `refine` worst points
   so far: each round tries a step up and down every coordinate (step 1/4 of the range, halved
   after a round without a worse point) and moves to the worst neighbour when it is worse.
   "Worse" is the objective of the search mode (`sil.mode`, when asked; else the first mode):
   the RMS tip error over the bound, any fault counting above every run without one.

Results are appended to samples.csv as tasks finish, one write per point (a row per mode), and
nothing of a finished point is kept in memory but what the search needs (the few worst points)
and one bit per Monte Carlo sample: memory stays bounded whatever the number of samples. A
campaign started again with the same settings and --out reads samples.csv, drops a point whose
rows were cut short, and runs only the points that are not there. Each point has a key of its
own; a worker that dies has its running tasks re-run by the scheduler, and a point's rows are
written once, when its first result arrives.
"""

from __future__ import annotations

import csv
import heapq
import io
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import config
from ..outputs import write_atomic
from ..sil.arm import SilArm
from . import runner
from .sample import corner_points, lhs_points, mc_point, pattern_neighbours, values_of

__all__ = ["Settings", "Context", "evaluate", "Store", "Campaign", "CSV_TAIL", "FAULT_WEIGHT"]

CSV_TAIL = ("rms_tip_error_m", "max_tip_error_m", "peak_voltage_V", "fault", "fault_step", "cpu_s")
FAULT_WEIGHT = 1e3  # objective of a run that faulted: this plus its RMS over the bound
REFINE_STEP0 = 0.25  # first step of the pattern search, in units of each field's range


@dataclass
class Settings:
    """What makes a campaign: equal settings, equal results (a resume must match them)."""

    config: str
    config_hash: str
    samples: int
    seed: int
    modes: list[str]
    vary: dict
    corners: bool
    lhs: int
    refine: int
    refine_rounds: int
    search_mode: str
    bound_m: float
    tip_rms_bound: float
    stroke_m: float

    @classmethod
    def of(cls, cfg, samples: int | None, modes: list[str]) -> Settings:
        from ..sil.harness import sil_settings

        r = cfg.robust
        sil = sil_settings(cfg)  # [sil] is optional: its defaults then
        search = sil["mode"] if sil["mode"] in modes else modes[0]
        stroke = abs(float(cfg.task.stroke))
        return cls(
            config=str(cfg.path),
            config_hash=cfg.hash,
            samples=int(r.samples if samples is None else samples),
            seed=int(r.seed),
            modes=list(modes),
            vary=config.robust_vary(cfg),
            corners=bool(r.corners),
            lhs=int(r.lhs),
            refine=int(r.refine),
            refine_rounds=int(r.refine_rounds),
            search_mode=search,
            bound_m=float(sil["tip_rms_bound"]) * stroke,
            tip_rms_bound=float(sil["tip_rms_bound"]),
            stroke_m=stroke,
        )

    def to_json(self) -> dict:
        return dict(self.__dict__)

    @property
    def names(self) -> list[str]:
        return list(self.vary)


@dataclass
class Context:
    """What every task needs, sent once to every worker: the design (as its validated dict),
    its encoded tables, the modes and the uncertain fields."""

    design: dict
    design_path: str
    tables: runner.TableSet
    modes: list[str]
    vary: dict


_DESIGNS: dict[str, object] = {}


def _design(ctx: Context):
    key = json.dumps(ctx.design, sort_keys=True)
    cfg = _DESIGNS.get(key)
    if cfg is None:
        cfg = config.validate(ctx.design, Path(ctx.design_path))
        _DESIGNS.clear()
        _DESIGNS[key] = cfg
    return cfg


def evaluate(ctx: Context, pid: str, phase: str, u: list[float], traces: bool = False) -> dict:
    """One point in every mode: the truth arm of u, the design's firmware on it."""
    c0 = time.process_time()
    design = _design(ctx)
    values = values_of(ctx.vary, u)
    arm = SilArm(config.truth_config(design, values))
    steps = runner.grid_steps(design.task.end_time, design.loop.sample_period)
    plan = runner.plan_bytes(arm, steps + runner.AFTER_FAULT_STEPS + 1 + runner.fast_node.NOISE_MARGIN)
    runs = {mode: runner.run_arm(design, ctx.tables, arm, mode, plan=plan, traces=traces) for mode in ctx.modes}
    out = {
        "id": pid,
        "phase": phase,
        "u": [float(x) for x in u],
        "values": values,
        "runs": {m: r if traces else _measures(r) for m, r in runs.items()},
        "cpu_s": time.process_time() - c0,
        "worker_pid": os.getpid(),
    }
    return out


def _measures(r: runner.ArmRun) -> dict:
    return {
        "rms_tip_error_m": r.rms_tip_error_m,
        "max_tip_error_m": r.max_tip_error_m,
        "peak_voltage_V": r.peak_voltage_V,
        "fault": r.fault,
        "fault_step": r.fault_step,
    }


def objective(m: dict, bound: float) -> float:
    return m["rms_tip_error_m"] / bound + (FAULT_WEIGHT if m["fault"] else 0.0)


class Store:
    """samples.csv and campaign.json in `out`: what is done, appended point by point."""

    def __init__(self, out: Path, settings: Settings):
        self.out = Path(out)
        self.s = settings
        self.csv = self.out / "samples.csv"
        self.header = ["sample", "phase", "mode", *settings.names, *CSV_TAIL]
        self.mc_done = np.zeros(settings.samples, bool)
        self.other: dict[str, dict] = {}  # search points: id -> {u, objective}
        self.worst_mc: list[tuple[float, str]] = []  # heap of the search's starting points
        self.resumed = 0
        self._fh: Any = None

    # -- opening ----------------------------------------------------------------------------
    def settings_problem(self) -> str | None:
        """Why `out` cannot take this campaign (another campaign's settings), or None."""
        path = self.out / "campaign.json"
        if not path.exists():
            return None
        try:
            old = json.loads(path.read_text())["settings"]
        except (OSError, ValueError, KeyError):
            return f"{path}: not a campaign file"
        new = json.loads(json.dumps(self.s.to_json()))
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if diff:
            return f"{self.out} holds a campaign of other settings ({', '.join(diff)} differ): use another --out"
        return None

    def open(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        write_atomic(self.out / "campaign.json", json.dumps({"settings": self.s.to_json()}, indent=2) + "\n")
        kept: list[str] = []
        if self.csv.exists():
            kept = self._read_done()
        if not self.csv.exists() or kept is not None:
            write_atomic(self.csv, "".join(kept) if kept else self._header_line())
        self._fh = open(self.csv, "a", newline="")  # noqa: SIM115 - kept open for the campaign, closed by close()

    def _header_line(self) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.header)
        return buf.getvalue()

    def _read_done(self):
        """The complete points of an existing samples.csv; returns the lines to keep."""
        text = self.csv.read_text()
        lines = text.splitlines(keepends=True)
        if not lines or lines[0].rstrip("\n").split(",") != self.header:
            raise RuntimeError(f"{self.csv}: not this campaign's samples (header differs)")
        if lines and not lines[-1].endswith("\n"):
            lines = lines[:-1]  # a row cut short by a kill
        groups: dict[str, list[str]] = {}
        order: list[str] = []
        for line in lines[1:]:
            pid = line.split(",", 1)[0]
            if pid not in groups:
                groups[pid] = []
                order.append(pid)
            groups[pid].append(line)
        keep = [lines[0]]
        n = len(self.s.modes)
        for pid in order:
            rows = list(csv.reader(groups[pid]))
            if len(rows) != n or [r[2] for r in rows] != self.s.modes or any(len(r) != len(self.header) for r in rows):
                continue
            keep += groups[pid]
            self._note(pid, rows[0][1], self._objective_of(rows))
            self.resumed += 1
        return keep

    def _objective_of(self, rows) -> float:
        i = [r[2] for r in rows].index(self.s.search_mode)
        r = dict(zip(self.header, rows[i]))
        return objective({"rms_tip_error_m": float(r["rms_tip_error_m"]), "fault": r["fault"] or None}, self.s.bound_m)

    # -- bookkeeping ---------------------------------------------------------------------------
    def _note(self, pid: str, phase: str, obj: float) -> None:
        if phase == "mc":
            self.mc_done[int(pid.split("-")[1])] = True
        else:
            self.other[pid] = {"objective": obj}
        # the search starts from the worst points of every phase before it
        if phase != "refine":
            item = (obj, pid)
            if len(self.worst_mc) < max(self.s.refine, 1):
                heapq.heappush(self.worst_mc, item)
            elif item > self.worst_mc[0]:
                heapq.heapreplace(self.worst_mc, item)

    def done(self, pid: str) -> bool:
        if pid.startswith("mc-"):
            return bool(self.mc_done[int(pid.split("-")[1])])
        return pid in self.other

    def objective(self, pid: str) -> float:
        return self.other[pid]["objective"]

    def add(self, res: dict) -> bool:
        """Append one point's rows (once: a point already written is not written again)."""
        pid = res["id"]
        if self.done(pid):
            return False
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for mode in self.s.modes:
            m = res["runs"][mode]
            w.writerow(
                [
                    pid,
                    res["phase"],
                    mode,
                    *(repr(res["values"][n]) for n in self.s.names),
                    repr(m["rms_tip_error_m"]),
                    repr(m["max_tip_error_m"]),
                    repr(m["peak_voltage_V"]),
                    m["fault"] or "",
                    "" if m["fault_step"] is None else m["fault_step"],
                    f"{res['cpu_s'] / len(self.s.modes):.6f}",
                ]
            )
        assert self._fh is not None
        self._fh.write(buf.getvalue())  # one write per point: a kill cuts at most the last
        self._fh.flush()
        self._note(pid, res["phase"], objective(res["runs"][self.s.search_mode], self.s.bound_m))
        return True

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


@dataclass
class Campaign:
    """Runs the phases on a Dask client; `stream` takes the progress lines."""

    settings: Settings
    ctx: Context
    client: object
    store: Store
    workers: int
    stream: Any = field(default_factory=lambda: sys.stderr)
    ran: int = 0  # points run by this invocation
    cpu_s: float = 0.0  # their CPU time, summed over the workers
    wall_s: float = 0.0
    pids: set = field(default_factory=set)

    def _say(self, text: str) -> None:
        print(f"robust: {text}", file=self.stream, flush=True)

    def run(self) -> None:
        s = self.settings
        d = len(s.names)
        t0 = time.monotonic()
        if self.store.resumed:
            self._say(f"resuming {self.store.out}: {self.store.resumed} points already done")
        self._ctx_future = self.client.scatter(self.ctx, broadcast=True, hash=False)  # type: ignore[attr-defined]
        mc = ((f"mc-{i}", "mc", mc_point(s.seed, i, d)) for i in range(s.samples))
        self._batch("monte carlo", mc, s.samples)
        search = []
        if s.corners and d:
            search += [(f"corner-{k}", "corner", u) for k, u in enumerate(corner_points(d))]
        search += [(f"lhs-{k}", "lhs", u) for k, u in enumerate(lhs_points(s.seed, s.lhs, d))]
        self._batch("worst-case search: corners and hypercube", iter(search), len(search))
        self._refine(d)
        self.wall_s = time.monotonic() - t0

    def _u_of(self, pid: str) -> np.ndarray:
        """The unit-cube point of an id (every id names how its point was drawn)."""
        s, d = self.settings, len(self.settings.names)
        phase, _, rest = pid.partition("-")
        if phase == "mc":
            return mc_point(s.seed, int(rest), d)
        if phase == "corner":
            return corner_points(d)[int(rest)]
        if phase == "lhs":
            return lhs_points(s.seed, s.lhs, d)[int(rest)]
        return self._refine_u[pid]

    def _refine(self, d: int) -> None:
        s = self.settings
        self._refine_u: dict[str, np.ndarray] = {}
        if not (s.refine and s.refine_rounds and d):
            return
        starts = sorted(self.store.worst_mc, reverse=True)[: s.refine]
        cur = [(self._u_of(pid), obj, pid) for obj, pid in starts]
        step = [REFINE_STEP0] * len(cur)
        for rnd in range(s.refine_rounds):
            todo = []
            for k, (u, _, _) in enumerate(cur):
                for j, v in enumerate(pattern_neighbours(u, step[k])):
                    if np.array_equal(v, u):
                        continue
                    pid = f"refine-{rnd}-{k}-{j}"
                    self._refine_u[pid] = v
                    todo.append((pid, "refine", v))
            self._batch(f"worst-case search: refinement round {rnd + 1}/{s.refine_rounds}", iter(todo), len(todo))
            for k, (_u, obj, _pid) in enumerate(cur):
                mine = [(self.store.objective(p), p) for p, _, _ in todo if p.startswith(f"refine-{rnd}-{k}-")]
                best = max(mine, default=(-math.inf, ""))
                if best[0] > obj:
                    cur[k] = (self._refine_u[best[1]], best[0], best[1])
                else:
                    step[k] /= 2.0

    def _batch(self, label: str, points, total: int) -> None:
        from distributed import as_completed

        window = max(4 * self.workers, 4)
        pending = 0
        t0 = last = time.monotonic()
        seen = 0
        ran = 0
        ac = as_completed([], with_results=True, loop=self.client.loop)  # type: ignore[attr-defined]

        def submit_next() -> bool:
            nonlocal seen, pending
            for pid, phase, u in points:
                seen += 1
                if self.store.done(pid):
                    continue
                fut = self.client.submit(  # type: ignore[attr-defined]
                    evaluate,
                    self._ctx_future,
                    pid,
                    phase,
                    [float(x) for x in u],
                    key=f"robust-{self.settings.config_hash[:8]}-{self.settings.seed}-{pid}",
                    pure=False,
                    retries=2,
                )
                ac.add(fut)
                pending += 1
                return True
            return False

        for _ in range(window):
            if not submit_next():
                break
        for _fut, res in ac:
            pending -= 1
            if self.store.add(res):
                ran += 1
                self.ran += 1
                self.cpu_s += res["cpu_s"]
                self.pids.add(res["worker_pid"])
            submit_next()
            now = time.monotonic()
            if now - last >= 2.0:
                last = now
                done = seen - pending
                rate = ran / (now - t0) if now > t0 else 0.0
                self._say(f"{label}: {done}/{total} ({100.0 * done / max(total, 1):.0f} %), {rate:.1f} points/s")
            if pending == 0 and not submit_next():
                break
        self._say(f"{label}: {total}/{total} done ({ran} run now) in {time.monotonic() - t0:.1f} s")
