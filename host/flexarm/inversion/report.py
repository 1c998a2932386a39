"""lambda0 and zero-dynamics reports for both models (what `flexarm lambda` prints)."""

from __future__ import annotations

import numpy as np

from . import exact, rack, spring_link

__all__ = ["spring_link_report", "rack_report", "report"]


def _pairs(z):
    z = np.asarray(z, dtype=complex)
    z = z[np.lexsort((z.imag, z.real))]
    return [[float(v.real), float(v.imag)] for v in z]


def spring_link_report(cfg, lam=None):
    arm = spring_link.SpringLink.from_config(cfg, lam)
    lam0 = spring_link.lambda0(arm)
    eig = spring_link.zero_dynamics_eigenvalues(arm)
    return {
        "model": "spring_link",
        "lambda": arm.lam,
        "lambda0": lam0,
        "p_lambda": arm.p,
        "zero_dynamics_eigenvalues": _pairs(eig),
        "stable": bool(arm.lam < lam0 and np.all(eig.real < 0)),
        "formula": "lambda0 = (I2 + m2 lc2^2) / (m2 l2 lc2)",
    }


def rack_report(cfg, lam=None, exact_lams=None):
    """lambda0 of the firmware's model (its N bare-beam modes, payload in the loop) and, for
    N = 1..4 and the plant's mode count, of the exact loaded modes and of that firmware basis;
    zero-dynamics eigenvalues at lambda; the exact beam's first real zero versus lambda (it exists
    for every lambda > 0: the exact lambda0 is 0)."""
    from .firmware import LAMBDA0_PAYLOAD

    lam = float(cfg.loop["lambda"] if lam is None else lam)
    arm = rack.rack_arm(cfg, lam=lam, payload=LAMBDA0_PAYLOAD)
    counts = sorted({1, 2, 3, 4, int(cfg.loop.modes), int(cfg.loop.plant_modes)})
    by_n = {str(N): rack.lambda0(rack.rack_arm(cfg, N, lam)) for N in counts}
    by_n_fw = {str(N): rack.lambda0(rack.rack_arm(cfg, N, lam, payload=LAMBDA0_PAYLOAD)) for N in counts}
    lam0 = by_n_fw[str(int(cfg.loop.modes))]
    eig = rack.zero_dynamics_eigenvalues(arm, lam)
    lams = np.linspace(0.1, 1.0, 19) if exact_lams is None else np.asarray(exact_lams)
    loc = exact.zero_locus(cfg, lams, beta_max=40.0)
    first_real = [None if not np.isfinite(r) else float(r) for r in loc[:, 0]]
    return {
        "model": f"rack_arm, {arm.n - 1} bare-beam modes, payload lumped (the firmware's basis)",
        "lambda": lam,
        "lambda0": lam0,
        "lambda0_by_modes": by_n,
        "lambda0_firmware_basis_by_modes": by_n_fw,
        "zero_dynamics_eigenvalues": _pairs(eig),
        "stable": rack.zero_dynamics_stable(arm, lam),
        "zero_dynamics_locus": [
            {"lambda": float(x), "eigenvalues": _pairs(rack.zero_dynamics_eigenvalues(arm, x))}
            for x in np.linspace(0.0, 1.0, 21)
        ],
        "exact": {
            "lambda": [float(x) for x in lams],
            "first_real_zero_per_s": first_real,
            "note": "the distributed beam has a real right-half-plane zero at every lambda > 0 "
            "(beyond |beta| = 40 for small lambda): exact lambda0 = 0; a truncated model only "
            "moves the loss of stability to a finite lambda0 that falls as modes are added",
        },
    }


def report(cfg, lam=None):
    return spring_link_report(cfg, lam) if cfg.kind == "spring_link" else rack_report(cfg, lam)
