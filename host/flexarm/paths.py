"""Where things are in the repository: the one home of every path the host code needs.

flexarm runs from its checkout (`pip install -e host`): the configs, the DBC, the firmware
sources and the build folder are found relative to this file, never relative to the caller's
working directory.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ROOT",
    "HOST",
    "CONFIGS",
    "DEFAULT_CONFIG",
    "FIRMWARE",
    "FIRMWARE_CORE",
    "DBC",
    "TABLES",
    "BUILD",
    "FIRMWARE_BUILD",
    "FIRMWARE_LINUX",
    "PLANT_NODE",
    "LOCKSTEP_LIB",
]

ROOT = Path(__file__).resolve().parents[2]  # the repository
HOST = ROOT / "host"
CONFIGS = HOST / "configs"
DEFAULT_CONFIG = CONFIGS / "default.toml"
FIRMWARE = ROOT / "firmware"
FIRMWARE_CORE = FIRMWARE / "core"
DBC = FIRMWARE / "protocol" / "flexarm.dbc"  # the CAN protocol, for the C and the host side
TABLES = ROOT / "tables"  # the committed firmware tables
BUILD = ROOT / "build"
FIRMWARE_BUILD = BUILD / "firmware"
FIRMWARE_LINUX = FIRMWARE_BUILD / "flexarm-linux"
PLANT_NODE = FIRMWARE_BUILD / "flexarm-plant-node"
LOCKSTEP_LIB = FIRMWARE_BUILD / "libflexarm-lockstep.so"  # the core in-process (make -C firmware lib)
