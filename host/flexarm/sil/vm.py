"""Where the SIL bus comes from: a native SocketCAN interface, or a throwaway VM with vcan.

vcan needs kernel CAN support. When the host kernel has an up CAN interface (vcan0 or can0),
the SIL runs on it directly. Otherwise we boot the host's own Debian kernel under QEMU with
virtme-ng (TCG only: nested KVM guests hang on the project's machines), load `vcan`, create
vcan0 inside and run a command there. The guest sees the host's file system read-only except
the `--rwdir` folders, so everything a run writes goes under one writable folder.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "ARPHRD_CAN",
    "PREFERRED",
    "VM_IFACE",
    "ICOUNT",
    "can_interfaces",
    "native_interface",
    "kernel_image",
    "vng_executable",
    "VMResult",
    "guest_script",
    "vng_command",
    "run_in_vm",
]

ARPHRD_CAN = 280  # /sys/class/net/IFACE/type of a CAN interface (linux/if_arp.h)
PREFERRED = ("vcan0", "can0")
VM_IFACE = "vcan0"
# Guest clock from the instruction count: 1 ns per guest instruction (a 1 GIPS machine), and
# idle time skipped. Timing inside the VM then depends on the code, not on the shared host's
# load: lockstep runs are deterministic and deadline misses mean "too slow on a 1 GIPS CPU".
ICOUNT = "-icount shift=0,sleep=off"


def can_interfaces(sysfs: Path = Path("/sys/class/net")) -> list[str]:
    """Names of the CAN interfaces that are up on this kernel (empty without CAN support)."""
    out = []
    for dev in sorted(sysfs.glob("*")):
        try:
            kind = int((dev / "type").read_text())
            flags = int((dev / "flags").read_text(), 16)
        except (OSError, ValueError):
            continue
        if kind == ARPHRD_CAN and flags & 0x1:  # IFF_UP
            out.append(dev.name)
    return out


def native_interface(requested: str | None = None, sysfs: Path = Path("/sys/class/net")) -> str | None:
    """The native bus to use: `requested` if it is an up CAN interface, else vcan0/can0, else None."""
    have = can_interfaces(sysfs)
    if requested is not None:
        return requested if requested in have else None
    for name in PREFERRED:
        if name in have:
            return name
    return None


def kernel_image(boot: Path = Path("/boot")) -> Path:
    """The newest Debian kernel image under /boot (what the VM boots)."""
    images = sorted(
        boot.glob("vmlinuz-*"),
        key=lambda p: [int(x) if x.isdigit() else x for x in p.name.replace("-", ".").split(".")],
    )
    if not images:
        raise FileNotFoundError("no /boot/vmlinuz-* (install linux-image-amd64: run make)")
    return images[-1]


def vng_executable() -> str:
    """virtme-ng's `vng`, preferably next to the running interpreter (the project's .venv)."""
    here = Path(sys.executable).parent / "vng"
    if here.exists():
        return str(here)
    found = shutil.which("vng")
    if not found:
        raise FileNotFoundError("vng (virtme-ng) not found: run make to set up .venv")
    return found


@dataclass(frozen=True)
class VMResult:
    returncode: int
    output: str  # guest console (stdout and stderr of the command)
    boot_and_run_s: float


def guest_script(command: list[str], iface: str = VM_IFACE) -> str:
    """Shell run inside the guest: make `iface` a vcan interface, then run `command`."""
    q = shlex.quote(iface)
    return f"modprobe vcan && ip link add dev {q} type vcan && ip link set up {q} && exec {shlex.join(command)}"


def vng_command(
    command: list[str],
    rwdir: Path,
    cwd: Path,
    cpus: int = 1,
    memory: str = "1G",
    kernel: Path | None = None,
    qemu_opts: str | None = None,
) -> list[str]:
    """The vng command line that boots a VM and runs `command` there with vcan0 up."""
    extra = ["--qemu-opts", qemu_opts] if qemu_opts else []
    return [
        vng_executable(),
        "--disable-kvm",
        "-r",
        str(kernel or kernel_image()),
        "--cpus",
        str(cpus),
        "--memory",
        memory,
        "--rwdir",
        str(rwdir),
        "--cwd",
        str(cwd),
        *extra,
        "--exec",
        guest_script(command),
    ]


def run_in_vm(
    command: list[str],
    rwdir: Path,
    cwd: Path | None = None,
    cpus: int = 1,
    memory: str = "1G",
    timeout_s: float = 1800.0,
    echo=None,
    qemu_opts: str | None = None,
) -> VMResult:
    """Boot a throwaway VM, create vcan0, run `command` (argv) in `cwd`; return its exit status.

    `rwdir` is the only folder the guest may write. `echo(line)` receives console lines as
    they come (progress of a long run); the full output is returned too.
    """
    rwdir = Path(rwdir).resolve()
    rwdir.mkdir(parents=True, exist_ok=True)
    cwd = Path(cwd or os.getcwd()).resolve()
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    argv = vng_command(command, rwdir, cwd, cpus, memory, qemu_opts=qemu_opts)
    t0 = time.monotonic()
    lines: list[str] = []
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
        text=True,
        errors="replace",
    )

    def pump():
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if echo is not None:
                echo(line.rstrip("\n"))

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        rc = proc.wait(timeout=timeout_s)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        reader.join(timeout=5.0)
    return VMResult(rc, "".join(lines), time.monotonic() - t0)
