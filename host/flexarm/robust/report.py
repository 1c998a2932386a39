"""robust.json and the plots of a campaign, from its samples.csv (read column by column).

Per mode, over the Monte Carlo samples (the search's points are not a random sample): the
fraction within the bound (no fault and RMS tip error <= sil.tip_rms_bound x stroke), quantiles
of the RMS and largest tip error and of the peak volts, fault counts, and the Spearman rank
correlation of the RMS error with each uncertain field (the sensitivity); over every point
(Monte Carlo and search) the worst case. Plots: errors.png (the RMS error's distribution per
mode, the bound), sensitivity.png (RMS error against each field, per mode), worst.png (the
worst case's tip error and volts against the design arm's, in every mode).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..outputs import write_atomic

__all__ = ["QUANTILES", "read_samples", "summary", "plot_errors", "plot_sensitivity", "plot_worst"]

QUANTILES = (0.05, 0.5, 0.95, 0.99, 1.0)


def read_samples(path: Path, names: list[str], modes: list[str]) -> dict:
    """{mode: {"phase", "sample", name..., "rms", "max", "peak", "fault"}} as arrays."""
    cols: dict[str, dict[str, list]] = {
        m: {k: [] for k in ("sample", "phase", *names, "rms", "max", "peak", "fault")} for m in modes
    }
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            c = cols[row["mode"]]
            c["sample"].append(row["sample"])
            c["phase"].append(row["phase"])
            for n in names:
                c[n].append(float(row[n]))
            c["rms"].append(float(row["rms_tip_error_m"]))
            c["max"].append(float(row["max_tip_error_m"]))
            c["peak"].append(float(row["peak_voltage_V"]))
            c["fault"].append(row["fault"])
    return {m: {k: np.asarray(v) for k, v in c.items()} for m, c in cols.items()}


def _quantiles(x: np.ndarray) -> dict:
    return {f"p{round(100 * q)}": float(np.quantile(x, q)) for q in QUANTILES} if len(x) else {}


def _spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    from scipy import stats

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(stats.spearmanr(x, y).statistic)


def summary(data: dict, names: list[str], bound: float) -> dict:
    out = {}
    for mode, c in data.items():
        mc = c["phase"] == "mc"
        rms, faults = c["rms"][mc], c["fault"][mc]
        ok = (faults == "") & (rms <= bound)
        counts: dict[str, int] = {}
        for f in faults[faults != ""]:
            counts[str(f)] = counts.get(str(f), 0) + 1
        bad = (c["fault"] != "").astype(float) * 1e3 + c["rms"] / bound  # the search's objective
        i = int(np.argmax(bad)) if len(bad) else None
        worst = None
        if i is not None:
            worst = {
                "sample": str(c["sample"][i]),
                "phase": str(c["phase"][i]),
                "values": {n: float(c[n][i]) for n in names},
                "rms_tip_error_m": float(c["rms"][i]),
                "max_tip_error_m": float(c["max"][i]),
                "peak_voltage_V": float(c["peak"][i]),
                "fault": str(c["fault"][i]) or None,
                "within_bound": bool(c["fault"][i] == "" and c["rms"][i] <= bound),
            }
        out[mode] = {
            "samples": int(mc.sum()),
            "within_bound": int(ok.sum()),
            "fraction_within_bound": float(ok.mean()) if mc.any() else None,
            "rms_tip_error_m": _quantiles(rms),
            "max_tip_error_m": _quantiles(c["max"][mc]),
            "peak_voltage_V": _quantiles(c["peak"][mc]),
            "faults": counts,
            "sensitivity_spearman": {n: _spearman(c[n][mc], rms) for n in names},
            "worst": worst,
            "points_searched": int((~mc).sum()),
        }
    return out


def write_json(path: Path, report: dict) -> None:
    write_atomic(path, json.dumps(report, indent=2) + "\n")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_errors(path: Path, data: dict, bound: float) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    allr = np.concatenate([c["rms"][c["phase"] == "mc"] for c in data.values()])
    allr = allr[allr > 0]
    lo, hi = (allr.min(), max(allr.max(), bound)) if len(allr) else (1e-7, bound)
    bins = np.geomspace(lo * 0.9, hi * 1.1, 50)
    for mode, c in data.items():
        r = c["rms"][c["phase"] == "mc"]
        ax.hist(r, bins=bins, histtype="step", lw=1.5, label=f"{mode} ({len(r)} samples)")
    ax.axvline(bound, color="k", ls="--", label=f"bound {bound:.3g} m")
    ax.set_xscale("log")
    ax.set_xlabel("RMS tip error (m)")
    ax.set_ylabel("samples")
    ax.set_title("Monte Carlo: RMS tip error per mode")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sensitivity(path: Path, data: dict, names: list[str], bound: float, sens: dict) -> None:
    plt = _plt()
    n = max(len(names), 1)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        for mode, c in data.items():
            mc = c["phase"] == "mc"
            rho = sens[mode]["sensitivity_spearman"].get(name)
            lab = f"{mode} (rho {rho:+.2f})" if rho is not None else mode
            ax.scatter(c[name][mc], c["rms"][mc], s=4, alpha=0.5, label=lab)
        ax.axhline(bound, color="k", ls="--", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel(name)
        ax.set_ylabel("RMS tip error (m)")
        ax.legend(fontsize=7, markerscale=2)
    for j in range(len(names), rows * cols):
        axes[j // cols][j % cols].axis("off")
    fig.suptitle("Sensitivity: RMS tip error against each uncertain field (Spearman rho)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_worst(path: Path, nominal: dict, worst: dict, title: str) -> None:
    """nominal, worst: {mode: runner.ArmRun with traces}."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for mode in nominal:
        n, w = nominal[mode], worst[mode]
        (line,) = a1.plot(n.t, n.tip - n.tip_desired, lw=0.8, label=f"{mode}, design arm")
        a1.plot(w.t, w.tip - w.tip_desired, lw=1.2, ls="--", color=line.get_color(), label=f"{mode}, worst case")
        a2.plot(n.t, n.volts, lw=0.8, color=line.get_color())
        a2.plot(w.t, w.volts, lw=1.2, ls="--", color=line.get_color())
    a1.set_ylabel("tip error (m)")
    a1.legend(fontsize=7, ncol=2)
    a2.set_ylabel("armature volts (V)")
    a2.set_xlabel("t (s)")
    import textwrap

    a1.set_title("\n".join(textwrap.wrap(title, 110)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
