"""Progress lines on stderr for work that takes more than a second."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """`with Progress("inverting", total) as p: ... p.step(k)`; silent for quick jobs."""

    def __init__(self, label: str, total: int, stream=None, after_s: float = 1.0, every_s: float = 1.0):
        self.label, self.total = label, max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.after_s, self.every_s = after_s, every_s
        self.t0 = self.last = 0.0
        self.shown = False

    def __enter__(self):
        self.t0 = self.last = time.monotonic()
        return self

    def step(self, done: int):
        now = time.monotonic()
        if now - self.t0 >= self.after_s and now - self.last >= self.every_s:
            self.last = now
            self.shown = True
            pct = 100.0 * done / self.total
            print(
                f"{self.label}: {done}/{self.total} ({pct:.0f} %), {now - self.t0:.1f} s", file=self.stream, flush=True
            )

    def __exit__(self, exc_type, exc, tb):
        if self.shown and exc_type is None:
            print(f"{self.label}: done in {time.monotonic() - self.t0:.1f} s", file=self.stream, flush=True)
        return False
