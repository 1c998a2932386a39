"""Frequency responses per volt from the IDENT segment: Welch's cross-spectra over whole
excitation periods, the coherence and the noise-and-distortion level of every excited line.

The measured periods (after `ident.settle_periods`) are Welch's segments: one period each, a
rectangular window and no overlap, so every excited line falls on a DFT bin and nothing leaks
(the multisine is periodic in the segment). For the input u (the volts the plant got, from
COMMAND) and each output y (encoder travel, root strain): H1 = S_uy / S_uu at the excited
lines and the coherence g^2 = |S_uy|^2 / (S_uu S_yy) (scipy.signal.csd, .welch, .coherence).

Two errors per line. Random: var |H1 - H| = |H|^2 (1 - g^2) / (n g^2) over n segments (Bendat &
Piersol). Deterministic: what repeats every period but is no response to the excitation -- the
encoder's and the strain gauge's quantisation of a periodic signal, friction's distortion --
shows at the unexcited bins of the period-averaged spectrum; the RMS of the eight unexcited bins
nearest each line, over |U| of the line, is its floor. The fit weighs each line by the root sum
of squares of the two. A line whose coherence is below the threshold is reported and left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .log import Samples

__all__ = ["CHANNELS", "NEIGHBOURS", "FRF", "estimate", "bands"]

CHANNELS = ("encoder", "strain")  # outputs: carriage travel (m/V), root strain (1/V)
NEIGHBOURS = 8  # unexcited bins per line for its distortion floor


@dataclass
class FRF:
    """Measured responses at the excited lines of the measured periods."""

    freq: np.ndarray  # Hz
    harmonics: np.ndarray  # DFT bins of one period
    H: dict[str, np.ndarray]  # per volt, complex
    sigma: dict[str, np.ndarray]  # std of H (complex), random and floor combined
    coherence: dict[str, np.ndarray]
    floor: dict[str, np.ndarray]  # distortion floor, as a fraction of |H|
    used: dict[str, np.ndarray]  # line kept for the fit
    segments: int
    min_coherence: float
    u_line_rms: float = 0.0  # RMS over lines of |U| per line (V)
    notes: list[str] = field(default_factory=list)


def _floor(Ybar: np.ndarray, k: np.ndarray) -> np.ndarray:
    """RMS of the period-averaged spectrum at the NEIGHBOURS unexcited bins nearest each line."""
    free = np.ones(Ybar.size, bool)
    free[0] = False
    free[k] = False
    idx = np.nonzero(free)[0]
    out = np.empty(k.size)
    for i, kk in enumerate(k):
        near = idx[np.argsort(np.abs(idx - kk), kind="stable")[:NEIGHBOURS]]
        out[i] = np.sqrt(np.mean(np.abs(Ybar[near]) ** 2))
    return out


def estimate(s: Samples, rows: int, first: int, last: int, harmonics: np.ndarray, min_coherence: float) -> FRF:
    """The FRF of run steps [first, last) (whole periods of `rows` steps) at `harmonics`."""
    n = (last - first) // rows
    fs = 1.0 / s.period_s
    u = s.volts[first : first + n * rows]
    outputs = {"encoder": s.encoder_m[first : first + n * rows], "strain": s.strain[first : first + n * rows]}
    kw = dict(fs=fs, window="boxcar", nperseg=rows, noverlap=0, detrend=False)
    _, Suu = signal.welch(u, **kw)
    k = np.asarray(harmonics, dtype=int)
    Ubar = np.fft.rfft(u.reshape(n, rows), axis=1).mean(axis=0)
    H, sigma, coh, floor, used = {}, {}, {}, {}, {}
    for name, y in outputs.items():
        _, Suy = signal.csd(u, y, **kw)
        _, g2 = signal.coherence(u, y, **kw)
        h = Suy[k] / Suu[k]
        g2k = np.clip(g2[k], 1e-12, 1.0)
        rand = np.abs(h) * np.sqrt((1.0 - g2k) / (n * g2k))
        Ybar = np.fft.rfft(y.reshape(n, rows), axis=1).mean(axis=0)
        fl = _floor(Ybar, k) / np.abs(Ubar[k])
        H[name] = h
        sigma[name] = np.hypot(rand, fl)
        coh[name] = g2k
        floor[name] = fl / np.abs(h)
        used[name] = g2k >= min_coherence
    return FRF(
        freq=k * fs / rows,
        harmonics=k,
        H=H,
        sigma=sigma,
        coherence=coh,
        floor=floor,
        used=used,
        segments=n,
        min_coherence=min_coherence,
        u_line_rms=float(np.sqrt(np.mean(np.abs(2 * Ubar[k] / rows) ** 2))),
    )


def bands(frf: FRF) -> list[dict]:
    """Per channel and octave band (from the lowest line): lines, lines left out for low
    coherence, the lowest and the median coherence, the median distortion floor."""
    out = []
    f0 = frf.freq[0]
    octave = np.floor(np.log2(frf.freq / f0) + 1e-9).astype(int)
    for name in CHANNELS:
        for b in np.unique(octave):
            m = octave == b
            g = frf.coherence[name][m]
            out.append(
                {
                    "channel": name,
                    "band_Hz": [float(f0 * 2.0**b), float(f0 * 2.0 ** (b + 1))],
                    "lines": int(m.sum()),
                    "excluded": int((~frf.used[name][m]).sum()),
                    "coherence_min": float(g.min()),
                    "coherence_median": float(np.median(g)),
                    "floor_median": float(np.median(frf.floor[name][m])),
                }
            )
    return out
