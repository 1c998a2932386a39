"""What a SIL run leaves behind: report.json, signals.csv, PNG plots, and the summary table.

The report's numbers are computed here from the logged signals (not taken from the firmware's
own status), so the checks judge the loop from the plant's side, as a test rig would.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "SIGNALS",
    "Check",
    "Signals",
    "rms",
    "error_metrics",
    "write_json",
    "plot",
    "TABLE_COLUMNS",
    "summary_table",
]

# Columns of signals.csv, in order, with their SI units.
SIGNALS = (
    ("t", "s"),
    ("tip_desired", "m"),
    ("tip", "m"),
    ("y_desired", "m"),
    ("y", "m"),
    ("y_estimate", "m"),
    ("volts", "V"),
    ("base", "m"),
    ("encoder", "count"),
    ("strain", "-"),
    ("force", "N"),
    ("moment", "N m"),
    ("state", "-"),
    ("mode", "-"),
)


@dataclass
class Check:
    name: str
    value: float | int | str | None
    bound: float | int | str | None
    passed: bool

    def to_dict(self):
        return {
            "name": self.name,
            "value": _jsonable(self.value),
            "bound": _jsonable(self.bound),
            "pass": bool(self.passed),
        }


@dataclass
class Signals:
    """Per-step log of one run, SI units; every array has one entry per control step."""

    columns: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_rows(cls, rows: list[tuple]) -> Signals:
        arr = np.asarray(rows, dtype=float).reshape(-1, len(SIGNALS))
        return cls({name: arr[:, i] for i, (name, _) in enumerate(SIGNALS)})

    @classmethod
    def from_csv(cls, text: str) -> Signals:
        lines = text.strip().splitlines()[1:]
        rows = [tuple(float(v) if v else math.nan for v in line.split(",")) for line in lines]
        return cls.from_rows(rows)

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["t"]) if self.columns else 0

    def to_csv(self) -> str:
        """The CSV text: 9 significant digits; an empty cell where a step has no value (no
        reading, no reference, the firmware's estimate that is not on the bus), never nan."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([f"{n} [{u}]" for n, u in SIGNALS])
        data = np.column_stack([self.columns[n] for n, _ in SIGNALS]) if len(self) else np.zeros((0, len(SIGNALS)))
        for row in data:
            w.writerow([f"{v:.9g}" if math.isfinite(v) else "" for v in row])
        return buf.getvalue()


def _jsonable(v):
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def error_metrics(sig: Signals) -> dict:
    """Tip and lambda-output errors and the peak command, over the logged steps."""
    tip_err = sig["tip"] - sig["tip_desired"]
    y_err = sig["y"] - sig["y_desired"]
    volts = sig["volts"]
    return {
        "rms_tip_error_m": rms(tip_err),
        "max_tip_error_m": float(np.max(np.abs(tip_err))) if tip_err.size else float("nan"),
        "rms_lambda_output_error_m": rms(y_err),
        "peak_voltage_V": float(np.max(np.abs(volts))) if volts.size else float("nan"),
    }


def write_json(path: Path, report: dict) -> None:
    def clean(o):
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return _jsonable(o)

    path.write_text(json.dumps(clean(report), indent=2, sort_keys=False) + "\n")


def plot(path: Path, sig: Signals, title: str) -> None:
    """Four panels: tip vs desired, lambda-output vs desired, armature volts, root strain."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = sig["t"]
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t, 1e3 * sig["tip_desired"], "k--", lw=1, label="desired")
    ax[0].plot(t, 1e3 * sig["tip"], lw=1, label="tip (plant)")
    ax[0].set_ylabel("tip [mm]")
    ax[1].plot(t, 1e3 * sig["y_desired"], "k--", lw=1, label="desired")
    ax[1].plot(t, 1e3 * sig["y"], lw=1, label="y (plant)")
    if np.any(np.isfinite(sig["y_estimate"])):
        ax[1].plot(t, 1e3 * sig["y_estimate"], lw=0.8, alpha=0.7, label="y (firmware estimate)")
    ax[1].set_ylabel("lambda-output [mm]")
    ax[2].plot(t, sig["volts"], lw=1)
    ax[2].set_ylabel("armature [V]")
    ax[3].plot(t, 1e6 * sig["strain"], lw=0.6)
    ax[3].set_ylabel("root strain [1e-6]")
    ax[3].set_xlabel("t [s]")
    for a in ax[:2]:
        a.legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


TABLE_COLUMNS = (
    ("scenario", "{}"),
    ("plant_node", "{}"),
    ("mode", "{}"),
    ("lambda", "{:.3f}"),
    ("steps", "{}"),
    ("rms_tip_error_m", "{:.3e}"),
    ("max_tip_error_m", "{:.3e}"),
    ("peak_voltage_V", "{:.2f}"),
    ("deadline_misses", "{}"),
    ("frames_lost", "{}"),
    ("rejected_frames", "{}"),
    ("fault", "{}"),
    ("real_time_factor", "{:.2f}"),
    ("pass", "{}"),
)


def summary_table(reports: list[dict]) -> str:
    """One line per run, fixed-width, for the terminal and docs/sil.md."""

    def cell(r, key, fmt):
        v = r.get(key)
        if key == "pass":
            v = "yes" if all(c["pass"] for c in r.get("checks", [])) else "NO"
        if v is None or (isinstance(v, float) and not math.isfinite(v)):  # no value (ident: no path)
            return "-"
        try:
            return fmt.format(v)
        except (ValueError, TypeError):
            return str(v)

    head = [k for k, _ in TABLE_COLUMNS]
    rows = [[cell(r, k, f) for k, f in TABLE_COLUMNS] for r in reports]
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]

    def line(cells):
        return "  ".join(c.rjust(w) for c, w in zip(cells, widths))

    return "\n".join([line(head)] + [line(r) for r in rows])
