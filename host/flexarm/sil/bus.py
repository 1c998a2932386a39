"""SocketCAN helpers shared by the SIL nodes: open a bus, a candump logger, a round-trip probe."""

from __future__ import annotations

import shutil
import statistics
import subprocess
import time
from pathlib import Path

import can

__all__ = ["VIRTUAL", "open_bus", "roundtrip", "PythonLogger", "logger", "CandumpLogger"]

VIRTUAL = "virtual:"  # iface prefix of python-can's in-process bus (tests, no kernel CAN)


def open_bus(iface: str, receive_own: bool = False) -> can.BusABC:
    """A raw SocketCAN socket on `iface` (classic CAN frames); "virtual:NAME" is python-can's
    in-process virtual bus, for tests of the node logic where the kernel has no CAN."""
    if iface.startswith(VIRTUAL):
        return can.Bus(interface="virtual", channel=iface[len(VIRTUAL) :], receive_own_messages=receive_own)
    return can.Bus(interface="socketcan", channel=iface, receive_own_messages=receive_own)


def roundtrip(iface: str, count: int = 200) -> dict:
    """Send `count` frames from one socket to another on `iface`; latency statistics in s.

    Checks the bus end to end (frames arrive, in order, with their payload) before a run.
    """
    a, b = open_bus(iface), open_bus(iface)
    lat = []
    try:
        for k in range(count):
            payload = k.to_bytes(4, "little")
            t0 = time.perf_counter()
            a.send(can.Message(arbitration_id=0x7F0, data=payload, is_extended_id=False))
            msg = b.recv(timeout=1.0)
            if msg is None or msg.arbitration_id != 0x7F0 or bytes(msg.data) != payload:
                raise RuntimeError(f"round trip {k} on {iface}: got {msg}")
            lat.append(time.perf_counter() - t0)
    finally:
        a.shutdown()
        b.shutdown()
    return {"iface": iface, "frames": count, "median_s": statistics.median(lat), "max_s": max(lat)}


class PythonLogger:
    """Every frame on the bus in candump log format, from a python-can listener (virtual bus)."""

    def __init__(self, iface: str, path: Path):
        self.bus = open_bus(iface)
        self.writer = can.CanutilsLogWriter(str(path), channel=iface.split(":")[-1])
        self.notifier = can.Notifier(self.bus, [self.writer], timeout=0.01)

    def stop(self) -> None:
        time.sleep(0.02)
        self.notifier.stop()
        self.writer.stop()
        self.bus.shutdown()


def logger(iface: str, path: Path):
    """candump on a SocketCAN interface, a python-can listener on the virtual bus."""
    return PythonLogger(iface, path) if iface.startswith(VIRTUAL) else CandumpLogger(iface, path)


class CandumpLogger:
    """Every frame on the bus in candump's log format (`candump -L`), from a separate process.

    A separate process keeps the logging off the plant's time line; it sees the frames of all
    nodes, the harness's own included.
    """

    def __init__(self, iface: str, path: Path):
        exe = shutil.which("candump")
        if exe is None:
            raise FileNotFoundError("candump not found (Debian package can-utils: run make)")
        self.path = Path(path)
        # the log stays open for the logger process's whole life (closed in stop())
        self._fh = open(self.path, "wb")  # noqa: SIM115
        # -L: log format "(sec.usec) iface ID#DATA"; -d: also report frames dropped by the
        # logger's own socket, so a gap in the log is visible.
        self._proc = subprocess.Popen([exe, "-L", "-d", iface], stdout=self._fh, stderr=subprocess.DEVNULL)
        time.sleep(0.05)  # let candump bind before the first frame

    def stop(self) -> None:
        time.sleep(0.05)  # the last frames are in the socket buffer: let candump write them
        self._proc.terminate()
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
