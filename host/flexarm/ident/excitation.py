"""The IDENT run as the host designs it: the multisine, the friction ramp, the hold, the schedule.

The firmware plays what this module puts in its tables (firmware/core/ident.h): one period of
the multisine is the IDENT table, played `ident.periods` times from the start request, then the
friction ramp, while a weak PD on the encoder holds the carriage (fa_tables.h gives the law).

Multisine. `ident.lines` frequencies log-spaced from f_min to f_max are rounded to harmonics of
1/period (repeats merge: the low decade has fewer lines than asked), each with the same
amplitude, so every decade of the band gets about the same number of lines and the same power.
The harmonics in between stay unexcited: there the response is noise and nonlinear distortion
only, which is how `flexarm identify` weighs each line. Phases: Schroeder's, phi_i = -pi i (i + 1)
/ K over the K lines, then iterative clipping (clip at 1.6 times the RMS, keep the spectrum's
magnitudes, take the phases back; a fixed 300 rounds): the crest factor of the default 86 lines
falls from 3.4 to 2.0, so the same peak volts carry 1.7 times the RMS. The phases are rounded to
1 micro-radian and the signal is summed from its cosines, so the table's bytes do not depend on
the FFT's code path.

Pause and ramp. After the multisine, P = round(ramp_pause / period) steps of 0 V: the beam's
vibration at the end of the multisine decays (its first mode by e^-1 in about 1.4 s on the
default arm; left in, it is a force on the carriage that the ramp's friction balance would take
for friction). Then the ramp, Q = round(ramp_peak / (ramp_rate period)) steps a quarter, the
firmware's integer form: 0 V up to +peak, down through 0 to -peak, back to 0 (4Q steps), then
0 V.

Hold. The rigid carriage under the hold, M_t x'' + c_t x' + g (Kp x + Kd x') = 0 with the
design's total rigid mass M_t, viscous damping c_t (mechanical and back-EMF) and force per volt
g = K_tau / (R r_1): its slow pole at -w_h, w_h = 2 pi hold_bandwidth, needs
Kp = (c_t w_h - M_t w_h^2) / g with Kd = 0 while c_t >= 2 M_t w_h (the back-EMF alone damps the
carriage, as on the default arm); below that, the critically damped pair at -w_h:
Kp = M_t w_h^2 / g, Kd = (2 M_t w_h - c_t) / g. Both agree at c_t = 2 M_t w_h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import RACK_ARM, check_table

__all__ = [
    "CLIP_LEVEL",
    "CLIP_ROUNDS",
    "PHASE_STEP",
    "settings",
    "Multisine",
    "harmonics",
    "multisine",
    "Schedule",
    "schedule",
    "ramp",
    "hold_gains",
    "model_fields",
    "table",
]

CLIP_LEVEL = 1.6  # clipping level of the crest-factor rounds, in RMS
CLIP_ROUNDS = 300
PHASE_STEP = 1e-6  # rad: the phases' rounding grid


def settings(cfg) -> dict:
    """The [ident] section with its defaults filled in (the section is optional)."""
    section = next(s for s in RACK_ARM.sections if s.name == "ident")
    given = cfg.ident.to_dict() if "ident" in cfg else {}
    return check_table("ident", section, given)


@dataclass(frozen=True)
class Multisine:
    """One period of the excitation: `samples` (V, one per loop period) and its lines."""

    samples: np.ndarray  # (rows,)
    harmonics: np.ndarray  # excited DFT bins of one period (int)
    period_s: float
    dt: float
    phases: np.ndarray  # rad, of cos(2 pi k t / period + phase)
    line_amplitude_V: float  # amplitude of each cosine
    crest_factor: float

    @property
    def rows(self) -> int:
        return int(self.samples.size)

    @property
    def frequencies(self) -> np.ndarray:
        return self.harmonics / self.period_s


def harmonics(s: dict) -> np.ndarray:
    """The excited harmonics of 1/period: `lines` log-spaced frequencies rounded, repeats merged."""
    f = np.geomspace(s["f_min"], s["f_max"], s["lines"])
    k = np.unique(np.rint(f * s["period"]).astype(int))
    return k[k >= 1]


def _clip_rounds(k: np.ndarray, n: int) -> np.ndarray:
    """Schroeder's phases over the lines, then CLIP_ROUNDS rounds of clipping at CLIP_LEVEL RMS."""
    count = k.size
    i = np.arange(count)
    phi = -np.pi * i * (i + 1) / count
    spectrum = np.zeros(n // 2 + 1, complex)
    for _ in range(CLIP_ROUNDS):
        spectrum[:] = 0
        spectrum[k] = np.exp(1j * phi)
        x = np.fft.irfft(spectrum, n)
        level = CLIP_LEVEL * math.sqrt(float(np.mean(x * x)))
        phi = np.angle(np.fft.rfft(np.clip(x, -level, level))[k])
    return np.rint(phi / PHASE_STEP) * PHASE_STEP


def multisine(cfg) -> Multisine:
    """The IDENT table's period, scaled to the peak `ident.amplitude`."""
    s = settings(cfg)
    dt = float(cfg.loop.sample_period)
    n = int(round(s["period"] / dt))
    k = harmonics(s)
    phi = _clip_rounds(k, n)
    t = np.arange(n) / n
    x = np.cos(2 * np.pi * np.outer(t, k) + phi).sum(axis=1)
    scale = s["amplitude"] / float(np.max(np.abs(x)))
    x = x * scale
    crest = float(np.max(np.abs(x)) / math.sqrt(float(np.mean(x * x))))
    return Multisine(x, k, float(s["period"]), dt, phi, scale, crest)


@dataclass(frozen=True)
class Schedule:
    """Run steps of the IDENT mode (firmware/core/ident.h), counted from the start request."""

    rows: int  # one multisine period
    periods: int
    settle_periods: int
    quarter: int  # Q, steps of a quarter ramp
    ramp_step_V: float  # d = peak / Q (float32, as the firmware)
    dt: float
    pause: int = 0  # P, steps at 0 V before the ramp

    @property
    def excite_steps(self) -> int:
        return self.periods * self.rows

    @property
    def end_step(self) -> int:
        return self.excite_steps + self.pause + 4 * self.quarter

    def measured(self) -> tuple[int, int]:
        """Run steps [first, last) of the periods flexarm identify uses."""
        return self.settle_periods * self.rows, self.excite_steps

    def ramp_steps(self) -> tuple[int, int]:
        """Run steps [first, last) of the ramp (after the pause)."""
        return self.excite_steps + self.pause, self.end_step


def schedule(cfg) -> Schedule:
    s = settings(cfg)
    dt = float(cfg.loop.sample_period)
    rows = int(round(s["period"] / dt))
    f32 = np.float32
    peak = f32(s["ramp_peak"])
    quarter = 0 if peak <= 0 else int(peak / (f32(s["ramp_rate"]) * f32(dt)) + f32(0.5))
    step = float(peak / f32(quarter)) if quarter else 0.0
    pause = int(f32(s["ramp_pause"]) / f32(dt) + f32(0.5))
    return Schedule(rows, int(s["periods"]), int(s["settle_periods"]), quarter, step, dt, pause)


def ramp(sched: Schedule) -> np.ndarray:
    """The ramp's volts for j = 0 .. 4Q - 1 (the firmware's integer triangle)."""
    q, d = sched.quarter, np.float32(sched.ramp_step_V)
    j = np.arange(4 * q)
    out = np.where(j < q, j, np.where(j < 3 * q, 2 * q - j, j - 4 * q)).astype(np.float32) * d
    return out.astype(float)


def hold_gains(cfg) -> tuple[float, float]:
    """(Kp in V/m, Kd in V s/m) of the hold (module doc)."""
    from .. import beam

    arm = beam.RackArm.from_config(cfg, input="voltage")
    g = arm.torque_constant / (arm.resistance * arm.pinion_radius)
    c = arm.mechanical_damping + arm.emf_damping
    m = arm.total_mass
    w = 2 * math.pi * settings(cfg)["hold_bandwidth"]
    if c >= 2 * m * w:
        return (c * w - m * w * w) / g, 0.0
    return m * w * w / g, (2 * m * w - c) / g


def model_fields(cfg) -> dict:
    """The IDENT fields of the MODEL table (fa_model_t)."""
    s = settings(cfg)
    kp, kd = hold_gains(cfg)
    return {
        "ident_kp": kp,
        "ident_kd": kd,
        "ident_periods": float(s["periods"]),
        "ident_ramp_peak_V": s["ramp_peak"],
        "ident_ramp_rate_V_per_s": s["ramp_rate"],
        "ident_pause_s": s["ramp_pause"],
        "ident_travel_max": s["travel_max"],
    }


def table(cfg):
    """The IDENT table: one multisine period on the loop grid, volts (stored as Q15: the
    COMMAND frame's 1 mV is coarser than its 2^-15 of the peak)."""
    from ..codegen import Table

    ms = multisine(cfg)
    return Table(
        "ident",
        ms.samples[:, None],
        ("V",),
        ms.dt,
        0.0,
        "flexarm.ident.excitation.multisine",
        "One period of the IDENT multisine (played ident.periods times, then the friction ramp).",
        {
            "lines": int(ms.harmonics.size),
            "f_min_Hz": float(ms.frequencies[0]),
            "f_max_Hz": float(ms.frequencies[-1]),
            "crest_factor": ms.crest_factor,
            "line_amplitude_V": ms.line_amplitude_V,
        },
    )
