"""The CAN protocol on the host side: the one DBC (`firmware/protocol/flexarm.dbc`) through
cantools, with encode/decode helpers by message name.

The firmware's codec is generated from the same file at build time, so ids, lengths, scaling
and value tables live only in the DBC. Values are physical (SI) as the DBC scales them; the
raw sensor counts (encoder, strain gauge) are converted with the MODEL table's factors.
"""

from __future__ import annotations

from functools import cache

import cantools

from .paths import DBC

__all__ = [
    "DBC_PATH",
    "load_database",
    "message",
    "frame_id",
    "encode",
    "decode",
    "signal",
    "resolution",
    "signal_range",
    "invalid_value",
    "choices",
    "code",
]

DBC_PATH = DBC


@cache
def load_database(path: str | None = None) -> cantools.database.can.Database:
    """The parsed DBC (strict: overlapping or oversized signals are an error)."""
    db = cantools.database.load_file(str(path or DBC_PATH), strict=True)
    assert isinstance(db, cantools.database.can.Database), f"{path or DBC_PATH}: not a CAN database"
    return db


def message(name: str):
    """The DBC message called `name` (KeyError if there is none)."""
    return load_database().get_message_by_name(name)


def frame_id(name: str) -> int:
    return message(name).frame_id


def encode(name: str, values: dict, *, strict: bool = True) -> bytes:
    """Payload of message `name`; strict refuses values outside the DBC ranges."""
    return message(name).encode(values, strict=strict, scaling=True)


def decode(name_or_id: str | int, data: bytes, *, choices: bool = False) -> dict:
    """Signals of a payload by message name or frame id; choices=True gives value-table names."""
    db = load_database()
    msg = db.get_message_by_frame_id(name_or_id) if isinstance(name_or_id, int) else message(name_or_id)
    if len(data) != msg.length:
        raise ValueError(f"{msg.name}: {len(data)} bytes, the DBC says {msg.length}")
    return dict(msg.decode(bytes(data), decode_choices=choices, scaling=True))


def signal(message_name: str, signal_name: str):
    return message(message_name).get_signal_by_name(signal_name)


def resolution(message_name: str, signal_name: str) -> float:
    """Physical value of one raw count of the signal."""
    return float(signal(message_name, signal_name).scale)


def signal_range(message_name: str, signal_name: str) -> tuple[float, float]:
    """The DBC's (minimum, maximum) of the signal, physical."""
    s = signal(message_name, signal_name)
    return float(s.minimum), float(s.maximum)


def invalid_value(message_name: str, signal_name: str) -> float:
    """Physical value of a signed signal's most negative code, the sensor's invalid mark."""
    s = signal(message_name, signal_name)
    if not s.is_signed:
        raise ValueError(f"{signal_name} is unsigned: no invalid code")
    return -(2 ** (s.length - 1)) * s.scale + s.offset


def choices(message_name: str, signal_name: str) -> dict[int, str]:
    """Value table of the signal, code -> name."""
    return {int(k): str(v) for k, v in (signal(message_name, signal_name).choices or {}).items()}


def code(message_name: str, signal_name: str, name: str) -> int:
    """The code of value-table entry `name` of a signal; KeyError naming the DBC when there is none
    (callers resolve their names at import, so a renamed or missing entry fails at once)."""
    table = {v: k for k, v in choices(message_name, signal_name).items()}
    if name not in table:
        raise KeyError(
            f"{DBC.name}: {message_name}.{signal_name} has no value {name!r} (it has {', '.join(sorted(table))})"
        )
    return table[name]
