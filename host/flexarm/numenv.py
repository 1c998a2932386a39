"""The pinned numeric environment in which `flexarm tables` computes.

Why: the exact inverse (Hosono's series) amplifies round-off by about e^a, so its float64
results move at ~1e-11 relative with the code paths the CPU selects at run time, and about one
value in 5,000 then rounds to the neighbouring float32. Three libraries choose such paths:

- numpy dispatches its loops on the CPU (X86_V3 = AVX2/FMA, X86_V4 = AVX-512, ...);
- OpenBLAS (numpy's and scipy's, both DYNAMIC_ARCH builds) picks kernels per CPU core type;
- glibc's libm picks FMA variants of exp, sin, cos, pow, ... through ifuncs.

The pin switches all three to the paths that every x86-64 CPU able to run this numpy has
(numpy's baseline X86_V2, OpenBLAS's Nehalem kernels, glibc's SSE2 variants) and one BLAS
thread. It is set in the environment of a fresh process, because numpy, OpenBLAS and ld.so
read it only at load time; `verify` then checks inside that process that numpy and OpenBLAS
took it. With the locked wheels (host/requirements.lock) and the same glibc, the tables are
then byte-identical on any x86-64 machine. Elsewhere (e.g. aarch64) only the thread count is
pinned and byte identity is not promised (docs/tables.md says what is compared there).
"""

from __future__ import annotations

import codecs
import ctypes
import os
import platform
import signal
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["PIN", "is_x86_64", "pinned_environ", "is_active", "verify", "describe", "run_pinned"]

#: numpy's dispatch targets on x86-64 (numpy 2.4: numpy._core._multiarray_umath.__cpu_dispatch__).
NUMPY_DISPATCH_X86 = ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR")
#: OpenBLAS kernels for SSE4.2-class cores: every CPU that meets numpy's X86_V2 baseline has them.
OPENBLAS_CORE_X86 = "Nehalem"
#: glibc's libm variants beyond SSE2 (the FMA ones round differently).
GLIBC_HWCAPS_X86 = "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4"

_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def is_x86_64() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def _pin() -> dict[str, str]:
    if not is_x86_64():
        return dict(_THREADS)
    return {
        "NPY_DISABLE_CPU_FEATURES": " ".join(NUMPY_DISPATCH_X86),
        "OPENBLAS_CORETYPE": OPENBLAS_CORE_X86,
        "GLIBC_TUNABLES": GLIBC_HWCAPS_X86,
        **_THREADS,
    }


#: the variables the pin sets, with their values, for this architecture
PIN: dict[str, str] = _pin()


def pinned_environ(base: dict[str, str] | None = None) -> dict[str, str]:
    """`base` (default os.environ) with the pin applied over it."""
    env = dict(os.environ if base is None else base)
    env.update(PIN)
    return env


def is_active() -> bool:
    """True when this process was started with the pin in its environment."""
    return all(os.environ.get(k) == v for k, v in PIN.items())


def _openblas_corenames() -> dict[str, str]:
    """Core type that each loaded OpenBLAS reports, by library file name (Linux only)."""
    import numpy.linalg  # noqa: F401  (loads numpy's OpenBLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's)

    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return {}
    libs = sorted({line.split()[-1] for line in maps if "openblas" in line and line.endswith(".so")})
    names = {}
    for path in libs:
        lib = ctypes.CDLL(path)
        for sym in (
            "scipy_openblas_get_corename64_",
            "scipy_openblas_get_corename",
            "openblas_get_corename64_",
            "openblas_get_corename",
        ):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                names[Path(path).name] = fn().decode().strip()
                break
    return names


def verify() -> None:
    """Raise RuntimeError unless numpy and OpenBLAS in this process run on the pinned paths."""
    if not is_active():
        raise RuntimeError("the numeric environment is not pinned (start through run_pinned)")
    if not is_x86_64():
        return
    from numpy._core import _multiarray_umath as um  # type: ignore[attr-defined]

    dispatch = tuple(um.__cpu_dispatch__)
    if dispatch != NUMPY_DISPATCH_X86:
        raise RuntimeError(
            f"numpy dispatches {dispatch}, the pin knows {NUMPY_DISPATCH_X86}: update flexarm.numenv for this numpy"
        )
    active = [f for f in dispatch if um.__cpu_features__.get(f)]
    if active:
        raise RuntimeError(f"numpy still uses {active} although the pin disables them")
    cores = _openblas_corenames()
    wrong = {lib: core for lib, core in cores.items() if core.lower() != OPENBLAS_CORE_X86.lower()}
    if not cores or wrong:
        raise RuntimeError(f"OpenBLAS core type is not {OPENBLAS_CORE_X86}: {wrong or 'no OpenBLAS found'}")


def describe() -> dict:
    """What the manifest records: the pin and the library versions (never the host's CPU)."""
    import numpy
    import scipy

    return {
        "arch": "x86_64" if is_x86_64() else platform.machine().lower(),
        "pinned": dict(sorted(PIN.items())),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }


def _own_fd(stream, fd: int) -> bool:
    """True when `stream` writes straight to file descriptor `fd` (not a capture in memory)."""
    try:
        return stream.fileno() == fd
    except (AttributeError, OSError, ValueError):
        return False


def _relay(pipe, stream) -> None:
    """Copy a child's output pipe into a text stream as it comes (progress lines stay live)."""
    decoder = codecs.getincrementaldecoder("utf-8")("replace")
    for chunk in iter(lambda: pipe.read1(65536), b""):
        stream.write(decoder.decode(chunk))
        stream.flush()
    stream.write(decoder.decode(b"", final=True))


def run_pinned(argv: list[str]) -> int:
    """Run `python -m flexarm ARGV` in a fresh process with the pin; return its exit code.

    The child writes to this process's stdout/stderr: directly where they are real files, else
    (a caller that captures them in memory) through a relay. Ctrl-C reaches the child through
    the terminal's process group, so this process ignores SIGINT while it waits (a second,
    forwarded SIGINT could cut the child's clean-up short); SIGTERM sent to this process is
    passed on, so the child removes its staging folder as it does on SIGINT.
    """
    streams = [(sys.stdout, 1), (sys.stderr, 2)]
    pipes = [None if _own_fd(s, fd) else subprocess.PIPE for s, fd in streams]
    child = subprocess.Popen(
        [sys.executable, "-m", "flexarm", *argv], env=pinned_environ(), stdout=pipes[0], stderr=pipes[1]
    )
    relays = [
        threading.Thread(target=_relay, args=(pipe, s), daemon=True)
        for pipe, (s, _) in zip((child.stdout, child.stderr), streams)
        if pipe is not None
    ]
    for r in relays:
        r.start()
    main = threading.current_thread() is threading.main_thread()  # handlers need the main thread
    previous = {}
    if main:
        previous = {
            signal.SIGTERM: signal.signal(signal.SIGTERM, lambda signum, _f: child.send_signal(signum)),
            signal.SIGINT: signal.signal(signal.SIGINT, signal.SIG_IGN),
        }
    try:
        code = child.wait()
        for r in relays:
            r.join()
        return code
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
