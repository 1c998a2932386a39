"""All-or-nothing output directories.

A command stages every file it writes in a hidden sibling directory and moves them into the
target only when all of them exist, so a failure (bad input, a crash, Ctrl-C, SIGTERM: the CLI
turns SIGTERM into an exception like Ctrl-C's) leaves the target as it was: nothing half written.
`check_target` refuses a target that cannot be written before any work is done.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["OutputError", "check_target", "finite_or_none", "first_nonfinite", "staged", "write_atomic"]


class OutputError(ValueError):
    """An output path that cannot be used (the CLI prints it as one line, exit 2)."""


def check_target(target: str | Path, option: str = "--out") -> Path:
    """Refuse, before any computation, an output directory that `staged` could not fill: an
    existing path that is not a directory, a parent path through a file, a folder we cannot
    write in (the staging folder goes next to the target, so its parent must be writable)."""
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{option}: {target} exists and is not a directory")
    parent = target.resolve().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{option}: {probe} is not a directory, cannot create {target}")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: cannot write in {probe}")
    if target.is_dir() and not os.access(target, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: cannot write in {target}")
    return target


def first_nonfinite(obj, where: str = "") -> str | None:
    """Where the first NaN or infinity in a result is (dotted keys, [row, col] of arrays), or
    None: every command checks what it is about to write or print with it."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = first_nonfinite(v, f"{where}.{k}" if where else str(k))
            if bad is not None:
                return bad
        return None
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            bad = first_nonfinite(v, f"{where}[{i}]")
            if bad is not None:
                return bad
        return None
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "fc" or obj.size == 0:
            return None
        ok = np.isfinite(obj)
        if ok.all():
            return None
        idx = np.unravel_index(int(np.argmin(ok)), obj.shape)
        return f"{where}[{', '.join(str(int(i)) for i in idx)}]"
    if isinstance(obj, (float, complex, np.floating, np.complexfloating)):
        return None if np.isfinite(obj) else (where or "value")
    return None


def finite_or_none(obj):
    """The same JSON-like object with every NaN or infinity replaced by None: for diagnostics
    that may be unbounded (an error bound that overflowed), never for results."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        return None
    return obj


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM while the staging folder is removed (a second Ctrl-C must not
    leave it half deleted); they are delivered right after."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    except (AttributeError, ValueError, OSError):  # no pthread_sigmask, or not possible here
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def staged(target: str | Path):
    """Yield a staging directory; on success move its files into `target` (created if needed).

    Files are renamed one by one with os.replace, which is atomic per file on POSIX.
    """
    target = check_target(target, "output")
    parent = target.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    stage = None
    try:
        with _signals_held():  # a Ctrl-C right after mkdtemp must find `stage` set below
            stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=parent))
        yield stage
        target.mkdir(parents=True, exist_ok=True)
        for src in sorted(stage.rglob("*")):
            if src.is_dir():
                continue
            dst = target / src.relative_to(stage)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    finally:
        if stage is not None:
            with _signals_held():
                shutil.rmtree(stage, ignore_errors=True)


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Write one file atomically (temp file in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
