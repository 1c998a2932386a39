"""Figures (Agg): De Luca, Lucibello & Ulivi's Fig. 4-8 layout, zero-dynamics loci, the rack loop's pre-check."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from . import exact, rack, spring_link

__all__ = ["deluca_figure", "rack_locus_figure", "spring_locus_figure", "references_figure", "closed_loop_figure"]


def deluca_figure(arm, run, path, title):
    """(a) y(lambda), y(1) and 5 d; (b) torque u, q1 and 5 q2 - the layout of the paper's figures."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    y_lam, y_tip = run.output(arm, run.lam), run.output(arm, 1.0)
    a.plot(run.t, run.y_des, "k:", lw=1, label="desired")
    a.plot(run.t, y_lam, label=f"y({run.lam:g})")
    a.plot(run.t, y_tip, label="y(1) tip")
    a.plot(run.t, 5 * (y_lam - y_tip), label="5 d = 5 (y(lambda) - y(1))")
    a.set_ylabel("rad")
    a.set_title(f"{title}: outputs (a)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    b.plot(run.t, run.u, label="torque u (N m)")
    b.plot(run.t, run.q[:, 0], label="q1 (rad)")
    b.plot(run.t, 5 * run.q[:, 1], label="5 q2 (rad)")
    if run.diverged_at is not None:
        b.axvline(run.diverged_at, color="r", ls="--", lw=1, label=f"diverged {run.diverged_at:.3f} s")
    b.set_xlabel("t (s)")
    b.set_title("torque and coordinates (b)")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rack_locus_figure(cfg, path, lams=None, modes=(1, 2, 3, 4)):
    """|s| of the zero dynamics versus lambda for N modes (real pairs dashed: non-minimum phase)
    and the exact beam's first real zero and first imaginary zero."""
    lams = np.linspace(0.02, 1.0, 99) if lams is None else lams
    fig, ax = plt.subplots(figsize=(7, 5))
    for N in modes:
        arm = rack.rack_arm(cfg, N)
        im, re = [], []
        for lam in lams:
            r = rack.zero_dynamics_stiffness_ratios(arm, lam)
            nu = 1 / r.real
            im.append(np.sqrt(nu[nu > 0]).min() if np.any(nu > 0) else np.nan)
            re.append(np.sqrt(-nu[nu < 0]).min() if np.any(nu < 0) else np.nan)
        (line,) = ax.semilogy(lams, im, label=f"N={N}: lowest imaginary zero")
        ax.semilogy(lams, re, "--", color=line.get_color(), label=f"N={N}: real zero (NMP)")
        ax.axvline(rack.lambda0(arm), color=line.get_color(), lw=0.6, ls=":")
    loc = exact.zero_locus(cfg, lams[lams >= 0.1])
    ax.semilogy(lams[lams >= 0.1], loc[:, 0], "k--", lw=2, label="exact beam: first real zero")
    ax.semilogy(lams[lams >= 0.1], loc[:, 1], "k-", lw=1, label="exact beam: first imaginary zero")
    ax.set_xlabel("lambda (fraction of the beam length)")
    ax.set_ylabel("|s| of the zero (rad/s)")
    ax.set_title("zeros of y_lambda / u: assumed-modes models vs the distributed beam")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def spring_locus_figure(arm, path):
    """Zero-dynamics eigenvalues of model 1 as lambda goes from 0 to 1."""
    fig, ax = plt.subplots(figsize=(6, 4))
    lams = np.linspace(0, 1, 201)
    lam0 = spring_link.lambda0(arm)
    for lam in lams:
        e = spring_link.zero_dynamics_eigenvalues(arm.with_lambda(lam))
        ax.plot(e.real, e.imag, ".", ms=2, color="C0" if lam < lam0 else "C3")
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.set_xscale("symlog", linthresh=10)
    ax.set_title(f"zero dynamics, lambda in [0, 1] (red: lambda > lambda0 = {lam0:.3f})")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def references_figure(refs, path):
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a.plot(refs["t"], refs["y"], label=f"exact y at lambda = {refs['lambda']:g} ({refs['source']})")
    a.plot(refs["t"], refs["y_reduced"], "--", label="task profile imposed at lambda (De Luca's way)")
    a.plot(refs["t"], refs["tip_reduced"], ":", label="tip predicted by the reduced generator")
    a.set_ylabel("m")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    b.plot(refs["t"], refs["y"] - refs["y_reduced"], label=f"difference (RMS {refs['rms_difference']:.3g} m)")
    b.set_xlabel("t (s)")
    b.set_ylabel("m")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def closed_loop_figure(res, path):
    fig, (a, b, c) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    t = res["t"]
    a.plot(t, res["tip_des"], "k:", label="desired tip")
    a.plot(t, res["tip"], label="tip (plant)")
    a.plot(t, res["y_des"], "--", label="y_d (lambda)")
    a.plot(t, res["x_b"], label="carriage x_b")
    a.set_ylabel("m")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    b.plot(t, res["tip"] - res["tip_des"], label=f"tip error (RMS {res['tip_rms']:.3g} m)")
    b.plot(t, res["y_true"] - res["y_des"], label=f"lambda-point error (RMS {res['y_rms']:.3g} m)")
    b.set_ylabel("m")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    c.plot(t, res["volts"], label=f"armature volts (peak {res['peak_volts']:.3g} V)")
    if res["fault_at"] is not None:
        c.axvline(res["fault_at"], color="r", ls="--", label=f"divergence fault {res['fault_at']:.3f} s")
    c.set_xlabel("t (s)")
    c.set_ylabel("V")
    c.legend(fontsize=8)
    c.grid(alpha=0.3)
    a.set_title(f"lambda loop, {res['model_modes']}-mode model vs {res.get('plant', '')}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
