"""The identification of one IDENT log against its design config, start to end.

log (samples of the IDENT segment) -> frf (measured periods) -> fit (exact model) -> friction
(the ramp, with the fit's damping) -> the identified fields, their errors, the fields the data
cannot tell apart, the identified config's text and the report. `flexarm identify` and the
acceptance loop (acceptance.py) both call `identify`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import modes
from ..config import RACK_ARM
from ..inversion.firmware import encoder_m_per_count
from . import excitation, fit, frf, friction, log, output

__all__ = ["COULOMB_FIELDS", "MIN_COHERENCE", "Identification", "identify", "coulomb_field", "config_of"]

MIN_COHERENCE = 0.9  # lines below it are left out of the fit (and reported per band)
#: Candidate config fields of the carriage's Coulomb friction (the first the schema has).
COULOMB_FIELDS = ("rig.coulomb_friction",)


def coulomb_field() -> str | None:
    """The config field the Coulomb friction is written to (None: the schema has none)."""
    names = {f"{s.name}.{f.name}" for s in RACK_ARM.sections for f in s.fields}
    return next((n for n in COULOMB_FIELDS if n in names), None)


@dataclass
class Identification:
    cfg: Any
    log_path: Path
    samples: log.Samples
    frf: frf.FRF
    fit: fit.Fit
    friction: friction.Friction | None
    identifiability: list[dict]
    changes: dict[str, tuple[float, float, float]]  # field -> (value, sigma, design)
    text: str  # the identified config
    summary: dict = field(default_factory=dict)
    seconds: float = 0.0

    def report(self) -> dict:
        """JSON-ready summary (identify.json)."""
        f = self.fit
        return {
            "log": str(self.log_path),
            "source": self.samples.source,
            "config": str(getattr(self.cfg, "path", "")),
            "config_hash": self.cfg.hash,
            "segments": self.frf.segments,
            "lines": int(self.frf.freq.size),
            "min_coherence": self.frf.min_coherence,
            "bands": frf.bands(self.frf),
            "fitted": {n: {"value": f.values[n], "sigma": f.sigma[n], "design": f.design[n]} for n in fit.FITTED},
            "written": {n: {"value": v, "sigma": s, "design": d} for n, (v, s, d) in self.changes.items()},
            "delay_s": f.delay_s,
            "delay_sigma_s": f.delay_sigma_s,
            "chi2_per_dof": f.chi2_per_dof,
            "dof": f.dof,
            "solver": {"status": f.status, "message": f.message, "evaluations": f.nfev},
            "correlation": {"names": [*fit.FITTED, "delay"], "matrix": f.correlation.tolist()},
            "friction": None if self.friction is None else vars(self.friction),
            "identifiability": self.identifiability,
            **self.summary,
        }


def _arm_values(cfg, result: fit.Fit) -> dict[str, float]:
    values = fit.design_values(cfg)
    values.update(result.values)
    return values


def identify(
    log_path: str | Path, cfg, min_coherence: float = MIN_COHERENCE, progress=None, source_name: str | None = None
) -> Identification:
    """Identify the arm of `cfg` (its design) from the IDENT log at `log_path`.
    Raises log.LogError on a log that cannot serve."""
    t0 = time.monotonic()
    path = Path(log_path)
    samples = log.read(path, cfg)
    sched = excitation.schedule(cfg)
    ms = excitation.multisine(cfg)
    first, last = sched.measured()
    measured = frf.estimate(samples, sched.rows, first, last, ms.harmonics, min_coherence)
    if any(measured.used[ch].sum() < 2 for ch in frf.CHANNELS):
        bad = [ch for ch in frf.CHANNELS if measured.used[ch].sum() < 2]
        raise log.LogError(
            f"{path}: coherence below {min_coherence:g} at almost every line of {', '.join(bad)}: nothing to fit"
        )
    result = fit.fit(cfg, measured, sched.dt, progress=progress)
    values = _arm_values(cfg, result)
    arm = fit.arm_of(values)
    g = arm.torque_constant / (arm.resistance * arm.pinion_radius)
    c_frf = arm.mechanical_damping + arm.emf_damping
    c_sigma = max(result.sigma["carriage.rack_damping"], 1e-9 * c_frf)
    # friction from the ramp (when the log has it whole)
    ramp_from, ramp_to = sched.ramp_steps()
    fr = None
    if sched.quarter > 0 and len(samples) >= ramp_to:
        v_ms, _, _ = friction.derivatives(samples.encoder_m[first:last], sched.dt)
        fr = friction.estimate(
            log.segment(samples, ramp_from, ramp_to),
            v_ms,
            g,
            arm.total_mass,
            c_frf,
            c_sigma,
            encoder_m_per_count(cfg),
        )
    changes = {n: (result.values[n], result.sigma[n], result.design[n]) for n in fit.FITTED}
    notes = []
    if fr is not None and math.isfinite(fr.coulomb_N):
        # c_t from the ramp and the FRF together: the rack damping is what is left of it
        rest = c_frf - values["carriage.rack_damping"]
        c_s = fr.damping_Ns_per_m - rest
        if c_s > 0:
            changes["carriage.rack_damping"] = (c_s, fr.damping_sigma, result.design["carriage.rack_damping"])
        else:
            notes.append(f"friction: the ramp's damping leaves no rack damping ({c_s:g} N s/m): kept the FRF's")
        cf = coulomb_field()
        if cf is not None:
            changes[cf] = (max(fr.coulomb_N, 0.0), fr.coulomb_sigma_N, float(_field(cfg, cf)))
        else:
            notes.append("friction: the config has no Coulomb friction field: reported, not written")
    elif fr is not None:
        notes.append(fr.note)
    else:
        notes.append("friction: the log ends before the ramp, or the ramp is off: not identified")
    header = [
        f"Identified by flexarm identify from {source_name or path.name} ({samples.source}, "
        f"{measured.segments} periods, {int(measured.freq.size)} lines).",
        "Only the fields marked 'identified' differ from the design config; see docs/identify.md.",
    ]
    design_text = Path(cfg.path).read_text() if getattr(cfg, "path", None) else ""
    text = output.identified_text(design_text, changes, header)
    ids = fit.identifiability(cfg, measured, sched.dt, result)
    summary = _summary(cfg, values, changes, fr)
    summary["notes"] = notes
    return Identification(cfg, path, samples, measured, result, fr, ids, changes, text, summary, time.monotonic() - t0)


def _field(cfg, name: str) -> float:
    sec, key = name.split(".")
    return float(cfg[sec][key]) if sec in cfg and key in cfg[sec] else 0.0


def _summary(cfg, values: dict, changes: dict, fr) -> dict:
    """The quantities the acceptance checks: modal frequencies, K_tau/R, c_t, Coulomb friction."""
    ident_cfg = config_of(cfg, {n: v for n, (v, _, _) in changes.items()})
    f_design = modes.rack_natural_frequencies(cfg, 2) / (2 * np.pi)
    f_ident = modes.rack_natural_frequencies(ident_cfg, 2) / (2 * np.pi)
    return {
        "modal_frequencies_Hz": {"design": f_design.tolist(), "identified": f_ident.tolist()},
        "torque_per_ohm": {
            "design": cfg.motor.torque_constant / cfg.motor.resistance,
            "identified": values["motor.torque_constant"] / values["motor.resistance"],
        },
        "coulomb_N": None if fr is None else fr.coulomb_N,
        "coulomb_sigma_N": None if fr is None else fr.coulomb_sigma_N,
        "viscous_damping_Ns_per_m": None if fr is None else fr.damping_Ns_per_m,
    }


def config_of(cfg, values: dict[str, float]):
    """The design config with some fields changed, validated (a truth or an identified arm)."""
    from ..config import validate

    data = cfg.to_dict()
    for name, v in values.items():
        sec, key = name.split(".")
        data.setdefault(sec, {})[key] = v
    return validate(data)
