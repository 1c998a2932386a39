"""Collect every table the firmware needs from the host modules (config -> list of codegen.Table).

Sources, in the firmware's table order:

| table      | real source                                             |
| ---------- | ------------------------------------------------------- |
| u_ff       | flexarm.beam.inverse_dynamics (Sasaki inverse, volts)   |
| w_b_ref    | flexarm.beam.inverse_dynamics (base displacement)       |
| y_ref      | flexarm.inversion.firmware_references (y, y', y'' at λ) |
| correction | flexarm.statics.rack_base_correction                    |
| model      | flexarm.inversion.firmware_model (fa_model_t fields)    |

While a source module or function does not exist yet, a clearly labelled stand-in takes its
place (rigid-body inverse, zero correction, rigid one-coordinate model); its Table.source starts
with "stand-in" and the manifest says `"source": "stand-in"`. A source that exists but fails
raises: a stand-in never hides a broken real module.
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from . import codegen
from .codegen import Table
from .progress import Progress


def _find(module: str, name: str):
    """The function `module.name`, or None when the module or the function is not there yet."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module.startswith(exc.name):
            return None
        raise
    return getattr(mod, name, None)


def time_grid(end_time: float, period: float) -> np.ndarray:
    """Sample times 0, period, ..., end_time (inclusive, rounded to whole periods)."""
    return np.arange(int(round(end_time / period)) + 1) * period


# --- stand-ins (rigid arm) ------------------------------------------------------------------

def rigid_mass_damping(cfg) -> tuple[float, float]:
    """Translating mass and viscous damping of the arm as one rigid body on the rack.

    Beam, payload and carriage move together; the rotor and shaft inertias and frictions are
    reflected to the rack through r1 and r2 (J / r^2, eps / r^2)."""
    b, m, c = cfg.beam, cfg.motor, cfg.carriage
    beam_mass = b.density * b.width * b.thickness * b.length
    mass = (c.mass + beam_mass + cfg.payload.mass
            + m.rotor_inertia / c.pinion_radius**2 + m.shaft_inertia / m.shaft_radius**2)
    damping = (c.rack_damping + m.rotor_friction / c.pinion_radius**2
               + m.shaft_friction / m.shaft_radius**2)
    return mass, damping


def bang_bang(t, start, duration, stroke):
    """(x, x', x'') of the bang-bang move: +a for half the duration, then -a, a = 4 S / T^2."""
    a = 4.0 * stroke / duration**2
    tau = np.clip(t - start, 0.0, duration)
    first = tau < duration / 2
    x = np.where(first, 0.5 * a * tau**2, stroke - 0.5 * a * (duration - tau) ** 2)
    xd = np.where(first, a * tau, a * (duration - tau))
    inside = (t >= start) & (t < start + duration)
    xdd = np.where(inside, np.where(first, a, -a), 0.0)
    return x, xd, xdd


def ramp(t, amplitude, onset, rise):
    """Load ramped linearly from 0 at `onset` to `amplitude` at onset + rise."""
    return amplitude * np.clip((t - onset) / rise, 0.0, 1.0)


def standin_rigid_inverse(cfg, t):
    """Stand-in for beam.inverse_dynamics: armature volts and base motion of a rigid arm.

    The tip follows the move exactly when the base does (x_b = x_tip); the carriage force is
    f = M x'' + c x' + F_tip (the drive pushes against the tip force), and the armature
    voltage is V = (R r1 / K_tau) f + (K_b / r1) x' (drive equation of fa_tables.h)."""
    task, m, r1 = cfg.task, cfg.motor, cfg.carriage.pinion_radius
    x, xd, xdd = bang_bang(t, task.move_start, task.move_duration, task.stroke)
    mass, damping = rigid_mass_damping(cfg)
    f = mass * xdd + damping * xd + ramp(t, task.force_amplitude, task.force_onset, task.force_rise)
    volts = m.resistance * r1 / m.torque_constant * f + m.back_emf_constant / r1 * xd
    return volts, x, np.stack([x, xd, xdd], axis=1)


def standin_rigid_model(cfg) -> dict:
    """Stand-in for inversion.firmware_model: the rigid arm, q = [x_b] (n = 1, no modes).

    Continuous model M x'' = f - c x' - F_tip, discretised exactly with zero-order hold (the
    2x2 matrix exponential in closed form). The current-estimator gain L puts both observer
    poles at exp(-w_o T) with w_o = 2 pi 20 Hz, the loop gains give a 2 Hz critically damped
    output error. Sensor scales and limits are placeholders, not a design."""
    mass, damping = rigid_mass_damping(cfg)
    T = cfg.loop.sample_period
    a = damping / mass
    if a > 0:
        e = math.exp(-a * T)
        phi = np.array([[1.0, (1 - e) / a], [0.0, e]])
        gam = np.array([(T - (1 - e) / a) / a, (1 - e) / a]) / mass
    else:
        phi = np.array([[1.0, T], [0.0, 1.0]])
        gam = np.array([T**2 / 2, T]) / mass
    E = np.column_stack([-gam, np.zeros(2)])
    C = np.array([[1.0, 0.0], [0.0, 0.0]])
    L = np.zeros((2, 2))
    L[:, 0] = current_estimator_gain(phi, math.exp(-2 * math.pi * 20.0 * T))
    w_c = 2 * math.pi * 2.0
    m, r1 = cfg.motor, cfg.carriage.pinion_radius
    return {
        "n": 1, "A": phi, "B": gam, "E": E, "C": C, "L": L,
        "ay": np.array([0.0, -a]), "by": 1.0 / mass, "ew": np.array([-1.0 / mass, 0.0]),
        "cy": np.array([1.0]), "Kp": w_c**2, "Kd": 2 * w_c,
        "R": m.resistance, "K_tau": m.torque_constant, "K_b": m.back_emf_constant, "r1": r1,
        "supply_V": m.supply_voltage, "slew_V_per_s": 1e4,
        "y_err_max": 0.02, "state_max": np.array([1.0, 5.0]),
        "encoder_m_per_count": 2 * math.pi * r1 / 4096, "strain_per_unit": 1e-6,
        "lambda": cfg.loop["lambda"], "lambda0": 0.0,
    }


def current_estimator_gain(phi: np.ndarray, pole: float) -> np.ndarray:
    """Gain l of x^ = x- + l (z - c x-), c = [1, 0], for a 2x2 phi: both poles at `pole`.

    The error obeys e+ = (I - l c) phi e; its characteristic polynomial is
    z^2 - (tr phi - (l c phi) trace) z + det((I - l c) phi), matched to (z - pole)^2."""
    p11, p12, p21, p22 = phi.ravel()
    # (I - l c) phi = [[(1-l1) p11, (1-l1) p12], [p21 - l2 p11, p22 - l2 p12]]
    # trace = (1-l1) p11 + p22 - l2 p12 ; det = (1-l1)(p11 p22 - p12 p21) (l2 terms cancel)
    det_phi = p11 * p22 - p12 * p21
    l1 = 1.0 - pole**2 / det_phi
    l2 = ((1 - l1) * p11 + p22 - 2 * pole) / p12
    return np.array([l1, l2])


# --- collection -----------------------------------------------------------------------------

STANDIN = "stand-in"


def _inverse_tables(cfg, lam):
    """u_ff and w_b_ref (inverse grid) and (y, y', y'') at lambda on that grid."""
    t = time_grid(cfg.task.end_time, cfg.inverse.sample_period)
    inverse = _find("flexarm.beam", "inverse_dynamics")
    if inverse is None:
        volts, w_b, y = standin_rigid_inverse(cfg, t)
        return volts, w_b, y, f"{STANDIN}: rigid-body inverse (pipeline.standin_rigid_inverse)", {}
    with Progress("tables: inverse dynamics (%)", 100) as prog:
        res = inverse(cfg, lambdas=(lam,), t=t, progress=lambda done, total: prog.step(round(100 * done / total)))
    y = np.stack(res.outputs[lam], axis=1)
    notes = {"contour": res.contour, "error_estimate": res.error_estimate,
             "peak_voltage_V": res.peak_voltage_V, "preactuation_start_s": res.preactuation_start_s}
    return res.u, res.w_b, y, "flexarm.beam.inverse_dynamics", _jsonable(notes)


def _jsonable(x):
    """Plain JSON types (numpy scalars and arrays become floats and lists)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in np.asarray(x, dtype=object).ravel()] \
            if isinstance(x, np.ndarray) else [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def _find_inversion(name: str):
    """flexarm.inversion.NAME, or the same function in its submodule `firmware`."""
    return _find("flexarm.inversion", name) or _find("flexarm.inversion.firmware", name)


def _check_grid(what: str, t, t_loop, dt):
    t = np.asarray(t, dtype=float)
    if t.shape != t_loop.shape or np.max(np.abs(t - t_loop)) > 1e-9 * dt:
        raise codegen.CodegenError(f"{what}: not on the loop grid (0, {dt}, ..., end_time)")


def collect(cfg) -> list[Table]:
    """Every table of the firmware for config `cfg`, in SI units."""
    lam = cfg.loop["lambda"]
    dt_inv, dt_loop = cfg.inverse.sample_period, cfg.loop.sample_period
    t_loop = time_grid(cfg.task.end_time, dt_loop)
    tables = []
    model_table = _model_table(cfg)  # first: it refuses lambda >= lambda0 before the slow parts

    volts, w_b, y_inv, src, notes = _inverse_tables(cfg, lam)
    tables.append(Table("u_ff", volts[:, None], ("V",), dt_inv, 0.0, src,
                        "Armature-voltage feed-forward u_ff(t) of the inverse dynamics.", notes))
    tables.append(Table("w_b_ref", w_b[:, None], ("m",), dt_inv, 0.0, src,
                        "Base-displacement reference w_b(t) of the same inverse."))

    # On a common grid the exact inverse's y at lambda is the reference itself (what
    # firmware_references returns there too, at the cost of a second inversion); otherwise
    # firmware_references puts it on the loop grid.
    refs = _find_inversion("firmware_references")
    if dt_inv == dt_loop and not src.startswith(STANDIN):
        y, ysrc, ynotes = y_inv, f"{src} (y, y', y'' at lambda = {lam})", {}
    elif refs is not None:
        r = refs(cfg)
        _check_grid("firmware_references", r["t"], t_loop, dt_loop)
        y = np.stack([r["y"], r["yd"], r["ydd"]], axis=1)
        ysrc = f"flexarm.inversion.firmware_references ({r.get('source', '?')})"
        ynotes = _jsonable({k: r[k] for k in ("rms_difference", "lambda") if k in r})
    else:
        _, _, y = standin_rigid_inverse(cfg, t_loop)
        ysrc = f"{STANDIN}: rigid arm, y = tip move (inverse and loop grids differ)"
        ynotes = {}
    tables.append(Table("y_ref", y, ("m", "m/s", "m/s^2"), dt_loop, 0.0, ysrc,
                        "Lambda-output reference y, y', y'' on the loop grid.", ynotes))

    corr = _find("flexarm.statics", "rack_base_correction")
    if corr is not None:
        t_corr, dx_b = corr(cfg)
        _check_grid("statics.rack_base_correction", t_corr, t_loop, dt_loop)
        dx_b, csrc = np.asarray(dx_b, dtype=float), "flexarm.statics.rack_base_correction"
    else:
        dx_b, csrc = np.zeros(t_loop.size), f"{STANDIN}: zero correction"
    tables.append(Table("correction", dx_b[:, None], ("m",), dt_loop, 0.0, csrc,
                        "Base set-point correction (Bicchi-Melchiorri), added to y_d in the loop."))

    tables.append(model_table)
    return tables


def _model_table(cfg) -> Table:
    """The MODEL table; a lambda the model refuses (lambda >= lambda0) is a CodegenError."""
    fw_model = _find_inversion("firmware_model")
    if fw_model is not None:
        refused = _find("flexarm.inversion.firmware", "UnstableZeroDynamics") or ()
        try:
            model = fw_model(cfg)
        except refused as exc:
            raise codegen.CodegenError(str(exc)) from None
        msrc = "flexarm.inversion.firmware_model"
    else:
        model = standin_rigid_model(cfg)
        msrc = f"{STANDIN}: rigid one-coordinate model (pipeline.standin_rigid_model)"
    return Table("model", codegen.pack_model(model)[:, None], ("SI",), 0.0, 0.0, msrc,
                 "Constants of the firmware model, gains and observer (fa_model_t).")
