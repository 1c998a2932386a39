"""Acceptance in the loop: a truth arm the harness knows and `identify` does not, the IDENT run
of the firmware on it, the identification, and the tables before and after.

For each truth arm (drawn from a fixed seed with the robustness campaign's default uncertainty,
or the built-in one of `make identify`): the design's tables run the IDENT mode in the fast
lockstep path (flexarm.sil.lockstep: the compiled firmware core against the truth's reference
plant, which sticks and slips with the truth's friction), the log goes through `flexarm
identify` (the command itself), the identified config's tables are made, and the feed-forward
task runs on the truth arm with the design's and with the identified tables (and with the
truth's own, for the table). Checks:

- the first two natural frequencies (carriage free on the rack) within 0.5 % of the truth's;
- payload mass within 5 %, K_tau/R within 3 %, Coulomb friction (``rig.coulomb_friction``, the
  plant's stick-slip friction) within 20 % when the truth has some;
- the identified tables cut the ff-mode RMS tip error on the truth arm at least 5-fold.

Beside the checks the table shows the breakaway volts (the truth's closed form R F_s r_1/K_tau
and the ramp's estimate) and the ff error of the truth's own tables on the truth: with the
Coulomb feed-forward the best tables of this inverse can do on that arm (the floor the stiction
above F_c leaves), without it what no table of the linear inverse can beat (docs/identify.md).

    python -m flexarm.ident.acceptance [--builtin | --arms N] [--seed S] [--out DIR]

prints the table of every arm; `make identify` runs the built-in truth.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import cli, config, modes
from ..paths import BUILD, DEFAULT_CONFIG
from ..sil import lockstep
from ..sil.arm import SilArm
from ..sil.harness import task_steps
from . import excitation
from .identify import config_of, coulomb_field

__all__ = [
    "SEED",
    "UNCERTAINTY",
    "BUILTIN",
    "BUILTIN_RIG",
    "BOUNDS",
    "draw",
    "Case",
    "run_case",
    "main",
]

SEED = 13
#: the robustness campaign's default uncertainty of the truth: field -> (kind, lo, hi); "scale": the design
#: value times U(lo, hi), "logscale": times exp(U(log lo, log hi)), "value": U(lo, hi) itself,
#: "steps": an integer from lo to hi, each equally likely.
UNCERTAINTY: dict[str, tuple[str, float, float]] = {
    "payload.mass": ("scale", 0.7, 1.3),
    "beam.youngs_modulus": ("scale", 0.9, 1.1),
    "beam.kelvin_voigt": ("logscale", 0.5, 2.0),
    "motor.torque_constant": ("scale", 0.9, 1.1),
    "rig.coulomb_friction": ("value", 0.0, 0.3),
    "rig.latency_steps": ("steps", 0, 1),
}
#: The built-in truth of `make identify`: design value times these ...
BUILTIN: dict[str, float] = {
    "payload.mass": 1.25,
    "beam.youngs_modulus": 1.06,
    "beam.kelvin_voigt": 1.7,
    "motor.torque_constant": 0.92,
    "carriage.mass": 0.95,
}
#: ... and the rig's effects, these values (stiction above the Coulomb friction, which the
#: draws leave at F_s = F_c, and a step of sensor latency).
BUILTIN_RIG: dict[str, float] = {
    "rig.coulomb_friction": 0.2,
    "rig.static_friction_ratio": 1.3,
    "rig.latency_steps": 1,
}
BOUNDS = {"modal_frequency": 0.005, "payload_mass": 0.05, "torque_per_ohm": 0.03, "coulomb": 0.20, "ff_gain": 5.0}


def _fields() -> set[str]:
    return {f"{s.name}.{f.name}" for s in config.RACK_ARM.sections for f in s.fields}


def draw(cfg, arms: int, seed: int = SEED) -> list[dict[str, float]]:
    """`arms` truth overrides from the seed (fields the schema lacks are left out)."""
    rng = np.random.default_rng(seed)
    have = _fields()
    out = []
    for _ in range(arms):
        over = {}
        for name, (kind, lo, hi) in UNCERTAINTY.items():
            u = rng.uniform()  # drawn for every field, so the draws do not depend on the schema
            if name not in have:
                continue
            sec, key = name.split(".")
            if kind == "value":
                over[name] = lo + (hi - lo) * u
            elif kind == "steps":
                over[name] = int(lo) + min(int(u * (hi - lo + 1)), int(hi - lo))
            elif kind == "scale":
                over[name] = float(cfg[sec][key]) * (lo + (hi - lo) * u)
            else:
                over[name] = float(cfg[sec][key]) * math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u)
        out.append(over)
    return out


def builtin(cfg) -> dict[str, float]:
    have = _fields()
    over = {}
    for name, f in BUILTIN.items():
        if name not in have:
            continue
        sec, key = name.split(".")
        over[name] = float(cfg[sec][key]) * f
    over.update({name: v for name, v in BUILTIN_RIG.items() if name in have})
    return over


@dataclass
class Case:
    truth: dict[str, float]
    checks: dict[str, tuple[float, float, bool]] = field(default_factory=dict)  # name -> (value, bound, ok)
    table: list[tuple[str, str, str, str]] = field(default_factory=list)  # quantity, design, truth, identified
    ff_rms: dict[str, float] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(ok for *_, ok in self.checks.values())


def _tables(cfg):
    from ..commands.tables import generate

    encs, _ = generate(cfg)
    return encs


def run_case(cfg, truth: dict[str, float], out: Path, nominal_encs=None, progress=print) -> Case:
    """One truth arm through the whole flow (module doc); writes its logs and the identified
    config into `out`."""
    case = Case(dict(truth))
    t = time.monotonic()
    encs = nominal_encs if nominal_encs is not None else _tables(cfg)
    truth_cfg = config_of(cfg, truth)
    sched = excitation.schedule(cfg)
    progress(f"acceptance: IDENT run on the truth arm ({sched.end_step} steps, fast lockstep path)")
    run = lockstep.run(encs, cfg, "ident", sched.end_step + 20, plant=SilArm(truth_cfg))
    if run.fault is not None:
        raise RuntimeError(f"the IDENT run faulted: {run.fault} at run step {run.fault_step}")
    run.write(out / "ident")
    case.seconds["ident_run"] = time.monotonic() - t
    t = time.monotonic()
    progress("acceptance: flexarm identify")
    args = ["identify", str(out / "ident" / "frames.log"), "--out", str(out / "identified.toml")]
    if getattr(cfg, "path", None) is None:
        raise ValueError("acceptance: the design config must come from a file (flexarm identify reads it)")
    code = cli.main([*args, "--config", str(cfg.path)])
    if code != 0:
        raise RuntimeError(f"flexarm identify exited {code}")
    ident_cfg = config.load(out / "identified.toml")
    case.seconds["identify"] = time.monotonic() - t
    t = time.monotonic()
    progress("acceptance: tables of the identified config")
    ident_encs = _tables(ident_cfg)
    case.seconds["tables"] = time.monotonic() - t
    t = time.monotonic()
    steps = task_steps(cfg)
    sets = {"design tables": (cfg, encs), "identified tables": (ident_cfg, ident_encs)}
    sets["truth's own tables"] = (truth_cfg, _tables(truth_cfg))
    if "rig" in truth_cfg and truth_cfg.rig.coulomb_friction > 0:  # ... and the linear inverse's alone
        linear = config_of(truth_cfg, {"rig.coulomb_friction": 0.0})
        sets["truth's own, no friction feed-forward"] = (linear, _tables(linear))
    for name, (c, e) in sets.items():
        r = lockstep.run(e, c, "ff", steps, plant=SilArm(truth_cfg))
        err = r.signals["tip"] - r.signals["tip_desired"]
        case.ff_rms[name] = float(np.sqrt(np.mean(err * err)))
    case.seconds["ff_runs"] = time.monotonic() - t
    # the checks
    f_true = modes.rack_natural_frequencies(truth_cfg, 2) / (2 * np.pi)
    f_id = modes.rack_natural_frequencies(ident_cfg, 2) / (2 * np.pi)
    f_design = modes.rack_natural_frequencies(cfg, 2) / (2 * np.pi)
    for i in range(2):
        rel = abs(f_id[i] / f_true[i] - 1)
        case.checks[f"mode {i + 1} frequency"] = (rel, BOUNDS["modal_frequency"], rel <= BOUNDS["modal_frequency"])
        case.table.append((f"mode {i + 1} [Hz]", f"{f_design[i]:.4f}", f"{f_true[i]:.4f}", f"{f_id[i]:.4f}"))

    def value(c, name):
        sec, key = name.split(".")
        return float(c[sec][key]) if sec in c and key in c[sec] else 0.0

    rel = abs(value(ident_cfg, "payload.mass") / value(truth_cfg, "payload.mass") - 1)
    case.checks["payload mass"] = (rel, BOUNDS["payload_mass"], rel <= BOUNDS["payload_mass"])
    kr = [value(c, "motor.torque_constant") / value(c, "motor.resistance") for c in (cfg, truth_cfg, ident_cfg)]
    rel = abs(kr[2] / kr[1] - 1)
    case.checks["K_tau/R"] = (rel, BOUNDS["torque_per_ohm"], rel <= BOUNDS["torque_per_ohm"])
    for name in (
        "payload.mass",
        "payload.inertia",
        "beam.youngs_modulus",
        "beam.kelvin_voigt",
        "carriage.mass",
        "carriage.rack_damping",
    ):
        case.table.append(
            (name, f"{value(cfg, name):.5g}", f"{value(truth_cfg, name):.5g}", f"{value(ident_cfg, name):.5g}")
        )
    case.table.append(("K_tau/R [N m/(A ohm)]", f"{kr[0]:.5g}", f"{kr[1]:.5g}", f"{kr[2]:.5g}"))
    cf = coulomb_field()
    if cf is not None:
        fc = [value(c, cf) for c in (cfg, truth_cfg, ident_cfg)]
        if fc[1] > 0:  # within 20 % of the truth's (a relative bound: none when the truth has none)
            rel = abs(fc[2] / fc[1] - 1)
            case.checks["Coulomb friction"] = (rel, BOUNDS["coulomb"], rel <= BOUNDS["coulomb"])
        case.table.append((f"{cf} [N]", f"{fc[0]:.4g}", f"{fc[1]:.4g}", f"{fc[2]:.4g}"))
    rep = json.loads((out / "identified.json").read_text())
    fr = rep.get("friction") or {}

    def breakaway(c):
        m = c.motor
        ratio = float(c.rig.static_friction_ratio) if "rig" in c else 1.0
        return m.resistance * ratio * value(c, "rig.coulomb_friction") * c.carriage.pinion_radius / m.torque_constant

    u_b = fr.get("breakaway_V")
    case.table.append(
        (
            "breakaway R F_s r_1/K_tau [V]",
            f"{breakaway(cfg):.4g}",
            f"{breakaway(truth_cfg):.4g}",
            "-" if u_b is None else f"{u_b:.4g}",
        )
    )
    gain = case.ff_rms["design tables"] / case.ff_rms["identified tables"]
    case.checks["ff RMS tip error cut"] = (gain, BOUNDS["ff_gain"], gain >= BOUNDS["ff_gain"])
    case.table.append(
        (
            "ff RMS tip error [m]",
            f"{case.ff_rms['design tables']:.3e}",
            "",
            f"{case.ff_rms['identified tables']:.3e}",
        )
    )
    for name, label in (
        ("truth's own tables", "the truth's own tables"),
        ("truth's own, no friction feed-forward", "... no friction ff"),
    ):
        if name in case.ff_rms:
            case.table.append((f"  {label} [m]", "", f"{case.ff_rms[name]:.3e}", ""))
    return case


def print_case(i: int, case: Case) -> None:
    print(f"truth arm {i}: " + ", ".join(f"{k} = {v:.5g}" for k, v in case.truth.items()))
    print(f"  {'quantity':<30} {'design':>12} {'truth':>12} {'identified':>12}")
    for row in case.table:
        print(f"  {row[0]:<30} {row[1]:>12} {row[2]:>12} {row[3]:>12}")
    print(f"  {'check':<30} {'value':>12} {'bound':>12} {'ok':>12}")
    for name, (v, b, ok) in case.checks.items():
        print(f"  {name:<30} {v:>12.4g} {b:>12.4g} {'yes' if ok else 'NO':>12}")
    print("  seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in case.seconds.items()))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m flexarm.ident.acceptance", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    g = p.add_mutually_exclusive_group()
    g.add_argument("--builtin", action="store_true", help="the built-in perturbed truth (default)")
    g.add_argument("--arms", type=int, help="truth arms drawn from the seed")
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--out", default=str(BUILD / "identify"))
    args = p.parse_args(argv)
    cfg = config.load(args.config)
    truths = draw(cfg, args.arms, args.seed) if args.arms else [builtin(cfg)]
    print("acceptance: tables of the design config", file=sys.stderr)
    nominal = _tables(cfg)
    ok = True
    for i, truth in enumerate(truths):
        case = run_case(cfg, truth, Path(args.out) / f"arm{i}", nominal, progress=lambda m: print(m, file=sys.stderr))
        print_case(i, case)
        ok &= case.passed
    print(f"acceptance: {'all checks hold' if ok else 'SOME CHECKS FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
