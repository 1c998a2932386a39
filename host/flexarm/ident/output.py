"""What `flexarm identify` writes: the identified config, the report and the Bode plot.

The identified config is the design config's text with the fitted fields' values replaced in
place (a field the design left at its default is added to its section), each with its standard
error and the design value as a comment, and a header comment naming the log. Everything else
-- comments, order, every other value -- is the design's, so a diff shows what the run changed.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np

from .. import config
from .frf import CHANNELS, FRF

__all__ = ["number", "identified_text", "plot", "UNITS"]

UNITS = {"encoder": "m/V", "strain": "1/V"}
_KEY = re.compile(r"^(\s*)([A-Za-z0-9_]+)(\s*=\s*)([^#\n]*?)(\s*)(#.*)?$")
_SECTION = re.compile(r"^\s*\[([A-Za-z0-9_]+)\]\s*(#.*)?$")


def number(x: float, sigma: float | None = None) -> str:
    """A value with the digits its standard error justifies and two more (at least 6), TOML."""
    digits = 6
    if sigma is not None and sigma > 0 and x != 0:
        digits = max(6, int(math.ceil(math.log10(abs(x) / sigma))) + 2)
    text = f"{x:.{min(digits, 17)}g}"
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text


def identified_text(design_text: str, changes: dict[str, tuple[float, float, float]], header: list[str]) -> str:
    """The design config with `changes` (dotted field -> (value, sigma, design value)) applied."""
    lines = design_text.splitlines()
    todo = dict(changes)
    section = None
    last_key_line: dict[str, int] = {}
    for i, line in enumerate(lines):
        m = _SECTION.match(line)
        if m:
            section = m.group(1)
            last_key_line.setdefault(section, i)
            continue
        m = _KEY.match(line)
        if m and section is not None:
            last_key_line[section] = i
            name = f"{section}.{m.group(2)}"
            if name in todo:
                value, sigma, design = todo.pop(name)
                comment = f"# identified: +/- {number(sigma)} (1 sigma); design {number(design)}"
                lines[i] = f"{m.group(1)}{m.group(2)}{m.group(3)}{number(value, sigma)}  {comment}"
    # fields the design did not write (defaults): add them to their section, or a new one
    for name, (value, sigma, design) in sorted(todo.items()):
        sec, key = name.split(".")
        entry = f"{key} = {number(value, sigma)}  # identified: +/- {number(sigma)} (1 sigma); default {number(design)}"
        if sec in last_key_line:
            at = last_key_line[sec] + 1
            lines.insert(at, entry)
            for s, j in last_key_line.items():
                if j >= at:
                    last_key_line[s] = j + 1
            last_key_line[sec] = at
        else:
            lines += ["", f"[{sec}]", entry]
            last_key_line[sec] = len(lines) - 1
    text = "\n".join([*(f"# {h}" for h in header), *lines]) + "\n"
    config.validate(tomllib.loads(text))  # the result must be a valid config of its own
    return text


def plot(path: Path, frf: FRF, fine_freq: np.ndarray, fine: dict, at_lines: dict, title: str) -> None:
    """Measured against fitted Bode magnitude and phase per channel, the residuals relative to
    the measured error, and the coherence (lines left out of the fit in grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 2, figsize=(11, 10), sharex=True)
    for j, ch in enumerate(CHANNELS):
        H, used = frf.H[ch], frf.used[ch]
        f = frf.freq
        a = ax[0, j]
        a.loglog(fine_freq, np.abs(fine[ch]), "-", lw=1, label="fitted model")
        a.loglog(f[used], np.abs(H[used]), ".", ms=4, label="measured")
        if (~used).any():
            a.loglog(f[~used], np.abs(H[~used]), ".", color="0.6", ms=4, label="left out (coherence)")
        a.set_ylabel(f"|H| [{UNITS[ch]}]")
        a.set_title(f"{ch} per volt")
        a.legend(fontsize=7, loc="best")
        a = ax[1, j]
        a.semilogx(fine_freq, np.degrees(np.unwrap(np.angle(fine[ch]))), "-", lw=1)
        ph = np.degrees(np.angle(H))
        ref = np.degrees(np.unwrap(np.angle(at_lines[ch])))
        ph = ph + 360.0 * np.round((ref - ph) / 360.0)  # on the model's branch
        a.semilogx(f[used], ph[used], ".", ms=4)
        a.set_ylabel("phase [deg]")
        a = ax[2, j]
        r = np.abs(H - at_lines[ch]) / frf.sigma[ch]
        a.semilogx(f[used], r[used], ".", ms=4)
        a.set_ylabel("|residual| / sigma")
        a = ax[3, j]
        a.semilogx(f, frf.coherence[ch], ".", ms=4)
        a.axhline(frf.min_coherence, color="0.5", lw=0.8, ls="--")
        a.set_ylabel("coherence")
        a.set_xlabel("f [Hz]")
    for a in ax.ravel():
        a.grid(alpha=0.3, which="both")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
