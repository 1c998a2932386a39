"""Read back the C tables a firmware build carries (tables/*.c + manifest.json).

The SIL judges the loop against the references the firmware actually streams, so it reads the
generated arrays instead of recomputing them: the values in the C source are the stored float32
(or Q15) values exactly, and the manifest gives shape, format and scale.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .. import codegen

__all__ = ["manifest", "read_table", "read_model"]

_ARRAY = re.compile(r"_data\s*(?:\[[^\]]*\])?\s*=\s*\{(.*?)\};", re.S)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def manifest(tables_dir: Path) -> dict:
    return json.loads((Path(tables_dir) / "manifest.json").read_text())


def read_table(tables_dir: Path, name: str) -> np.ndarray:
    """Table `name` as (rows, cols) SI values, exactly as stored."""
    tables_dir = Path(tables_dir)
    info = next((t for t in manifest(tables_dir)["tables"] if t["name"] == name), None)
    if info is None:
        raise KeyError(f"{tables_dir}: no table {name!r} in manifest.json")
    text = (tables_dir / f"fa_table_{name}.c").read_text()
    m = _ARRAY.search(text)
    if m is None:
        raise ValueError(f"{tables_dir}/fa_table_{name}.c: no data array")
    body = re.sub(r"/\*.*?\*/", " ", m.group(1), flags=re.S)
    body = re.sub(r"\.\w+\s*=", " ", body)  # designated initialisers of the MODEL struct
    raw = np.array([float(x) for x in _NUMBER.findall(body)])
    rows, cols = int(info["rows"]), int(info["cols"])
    if raw.size != rows * cols:
        raise ValueError(f"{name}: {raw.size} values, manifest says {rows} x {cols}")
    if info["format"] == "q15":
        raw = raw * float(np.float32(info["scale"])) / codegen.Q15_ONE
    else:  # the C literals are the shortest decimals of float32 values: round back to them
        raw = raw.astype(np.float32).astype(float)
    return raw.reshape(rows, cols)


def read_model(tables_dir: Path) -> dict:
    """The firmware model (fa_model_t fields) of a tables directory."""
    return codegen.unpack_model(read_table(tables_dir, "model")[:, 0])
