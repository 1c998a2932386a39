"""The SIL's view of the DBC: build the HOST frames, decode the FIRMWARE frames, make garbage.

Everything about the frames comes from `firmware/protocol/flexarm.dbc` (through cantools);
nothing here repeats an id, a length or a scaling. A received frame that the DBC does not allow
(unknown id, wrong DLC, extended id, remote frame) decodes to (None, None): rejected.

Every value is brought into its signal's DBC range before cantools scales and casts it
(`saturate`), so no value can fail the encoding (cantools raises on an over-range value, strict
or not) or leave with another value; the firmware's C glue does the same before the generated
codec's casts. Sensor readings beyond their range, NaN or inf go out as the DBC's invalid code
instead (the sensor's over-range mark).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar

import can
import cantools
import numpy as np

from .. import protocol
from ..paths import DBC

__all__ = ["load_db", "Codec"]


def load_db(path: Path = DBC):
    """The project's CAN database (flexarm.protocol's, parsed once), or the one at `path`."""
    if path == DBC:
        return protocol.load_database()
    return cantools.database.load_file(str(path))


class Codec:
    # STATUS counters that run modulo their range (the host differences them).
    STATUS_COUNTERS: ClassVar[dict[str, int]] = {
        "rejected_dlc": 64,
        "rejected_id": 64,
        "rejected_stale": 64,
        "rejected_state": 64,
        "send_failures": 16,
    }

    def __init__(self, strain_per_unit: float, db=None):
        self.db = db or load_db()
        self.strain_per_unit = float(strain_per_unit)
        m = self.db.get_message_by_name
        self.m_sync, self.m_sensors, self.m_control = m("SYNC"), m("SENSORS"), m("CONTROL")
        self.by_id = {msg.frame_id: msg for msg in self.db.messages}
        self._range = {s.name: s for s in self.m_sensors.signals}

    def _frame(self, msg, values, strict=True) -> can.Message:
        return can.Message(arbitration_id=msg.frame_id, is_extended_id=False, data=msg.encode(values, strict=strict))

    @staticmethod
    def saturate(msg, values: dict) -> dict:
        """Every numeric value into its signal's [minimum, maximum]: beyond it (+-inf too) to the
        bound, NaN to the in-range value nearest 0. Value-table names (str) pass unchanged."""
        out: dict[str, str | int | float] = {}
        for name, v in values.items():
            s = msg.get_signal_by_name(name)
            if isinstance(v, str):
                out[name] = v
                continue
            lo = -math.inf if s.minimum is None else s.minimum
            hi = math.inf if s.maximum is None else s.maximum
            if isinstance(v, (int, np.integer)) and lo <= v <= hi:
                out[name] = int(v)
                continue
            x = float(v)
            if math.isnan(x):
                x = 0.0
            out[name] = min(max(x, lo), hi)
        return out

    def frame(self, name: str, values: dict) -> can.Message:
        """Any DBC message from physical values, saturated to the signals' ranges."""
        msg = self.db.get_message_by_name(name)
        return self._frame(msg, self.saturate(msg, values))

    def sync(self, step: int) -> can.Message:
        return self.frame("SYNC", {"sync_step": int(step) & 0xFFFFFFFF})

    def _raw_or_invalid(self, name: str, raw: float) -> float:
        """Clamp nothing: an over-range, NaN or infinite value is sent as the DBC's 'invalid'
        code (most negative)."""
        s = self._range[name]
        lo, hi = s.minimum, s.maximum
        if lo <= raw <= hi:
            return raw
        return -(2 ** (s.length - 1)) * s.scale  # physical value of the invalid raw code

    def sensors(self, s: dict, seq: int) -> can.Message:
        """SENSORS from the plant's readings: encoder counts, strain (-), force (N), moment (N m)."""
        with np.errstate(invalid="ignore", over="ignore"):
            strain_raw = float(np.round(s["root_strain"] / self.strain_per_unit))
        counts = float(s["encoder_counts"])
        values = {
            "encoder_counts": self._raw_or_invalid("encoder_counts", int(counts) if counts.is_integer() else counts),
            "root_strain_raw": self._raw_or_invalid("root_strain_raw", strain_raw),
            "tip_force": self._raw_or_invalid("tip_force", float(s["tip_force"])),
            "tip_moment": self._raw_or_invalid("tip_moment", float(s["tip_moment"])),
            "sensor_seq": int(seq) % 256,
        }
        return self._frame(self.m_sensors, values, strict=False)

    def control(self, request: str, mode: str, seq: int) -> can.Message:
        return self.frame("CONTROL", {"request": request, "control_mode": mode, "control_seq": int(seq) % 256})

    def decode(self, msg: can.Message) -> tuple[str | None, dict | None]:
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None, None
        return self.decode_frame(msg.arbitration_id, bytes(msg.data))

    def decode_frame(self, can_id: int, data: bytes) -> tuple[str | None, dict | None]:
        """A classic 11-bit frame by id and payload (None, None when the DBC rejects it)."""
        spec = self.by_id.get(can_id)
        if spec is None or len(data) != spec.length:
            return None, None
        return spec.name, spec.decode(bytes(data), decode_choices=False)

    def garbage(self, rng: np.random.Generator) -> can.Message:
        """One frame the DBC rejects: half unknown 11-bit ids, half known ids with a wrong DLC."""
        if rng.random() < 0.5:
            while True:
                fid = int(rng.integers(0, 0x800))
                if fid not in self.by_id:
                    break
            dlc = int(rng.integers(0, 9))
        else:
            spec = list(self.by_id.values())[int(rng.integers(0, len(self.by_id)))]
            fid = spec.frame_id
            dlc = int(rng.choice([n for n in range(9) if n != spec.length]))
        data = bytes(rng.integers(0, 256, size=dlc, dtype=np.uint8))
        return can.Message(arbitration_id=fid, is_extended_id=False, data=data, dlc=dlc)
