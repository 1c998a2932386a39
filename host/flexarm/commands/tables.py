"""`flexarm tables CONFIG --out DIR`: write the firmware's tables as C arrays (+ manifest.json).

A rack_arm config gives the rack arm's set (u_ff, w_b_ref, y_ref, correction, model); a dh_arm
config with a [schedule] gives the serial arm's joint set (joint_setpoint, joint_nominal,
joint_limits; flexarm.pipeline.collect_joint). A dh_arm config without a schedule or with more
than 8 joints, or a config of another kind, is refused in one line (exit 2) before any work;
a schedule sample without a solution ends with exit 3, like `flexarm correct --schedule`.

With `--format q15` the time series are stored as int16 with one full scale per table (the
MODEL table stays float32); the worst quantisation error of every column is printed and kept in
the manifest. With `--hex ADDR` the tables are also linked for the Cortex-M4 with section
.fa_tables at ADDR and that section is written as `fa_tables.hex` (needs arm-none-eabi-gcc).

The computation runs in a child process with the pinned numeric environment of
`flexarm.numenv` (the manifest records it), so equal inputs give byte-identical tables on any
x86-64 machine; `--numeric-env native` computes in this process as it is. A folder that already
holds exactly the bytes this run would write is left untouched (files, times and all), so
`make tables` and the targets that depend on it change `tables/` only when the config or the
code that produces it changed.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .. import codegen, config, numenv, pipeline, statics
from ..cli import EXIT_STUCK, UserError
from ..inversion import UnstableZeroDynamics
from ..outputs import check_target, finite_or_none, staged
from ..paths import FIRMWARE_CORE
from ..progress import Progress

FIRMWARE_INCLUDE = FIRMWARE_CORE


def add_parser(sub):
    p = sub.add_parser("tables", help="write the firmware tables as C arrays")
    p.add_argument("config", help="TOML config file")
    p.add_argument("--out", default="tables", help="output directory (default: tables)")
    p.add_argument(
        "--format",
        choices=sorted(codegen.FORMATS),
        default="f32",
        help="storage of the time-series tables (default f32)",
    )
    p.add_argument(
        "--hex",
        metavar="ADDR",
        type=_address,
        help="also write fa_tables.hex: section .fa_tables linked at ADDR, which must be "
        "where the firmware's linker script puts it (stm32f4.ld: 0x08020000)",
    )
    p.add_argument(
        "--numeric-env",
        choices=("pinned", "native"),
        default="pinned",
        help="pinned (default): compute in a fresh process on numpy's, OpenBLAS's and "
        "libm's baseline code paths, for tables that are byte-identical on any "
        "x86-64 CPU; native: in this process, with whatever the CPU selects",
    )
    p.set_defaults(run=run, prepare=prepare)
    return p


def check_firmware_model(cfg):
    """The firmware's model first (50 ms): a lambda at or above lambda0 is refused as before,
    and an observer whose Riccati equation has no reliable solution (the process noises against
    the sensor noise; the ranges leave few such configs) names the noise fields, one line, exit
    2, instead of a LinAlgError after minutes of work."""
    import numpy as np

    from ..inversion import firmware as fw

    try:
        return fw.firmware_model(cfg)
    except fw.UnstableZeroDynamics:
        raise
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise config.ConfigError(
            "loop.kalman_force_noise",
            "the observer's Riccati equation has no reliable "
            "solution with these process noises (loop.kalman_force_noise, "
            "kalman_modal_noise) against the sensor noise (sensors.*, loop.strain_per_count): "
            f"{exc}",
        ) from None


def prepare(args):
    """Every check before the work: the config, its kind (a dh_arm needs a schedule and at most
    8 joints), the output folder."""
    from ..cli import UserError

    cfg = config.load(args.config)
    config.require_kind(cfg, ("rack_arm", "dh_arm"), "tables")
    why = refusal(cfg)
    if why is not None:
        raise UserError(f"tables: {why}")
    if cfg.kind == "rack_arm":
        config.task_rules(cfg.to_dict())
        rows = config.samples(cfg.task.end_time, cfg.loop.sample_period)
        size = rows * 3 * 4  # y_ref: 3 float32 columns, the largest table
        if size > codegen.TABLE_MAX_BYTES:
            raise config.ConfigError(
                "loop.sample_period",
                f"{int(rows)} rows make a y_ref table of {int(size)} bytes, "
                f"the firmware takes at most {codegen.TABLE_MAX_BYTES} "
                "(FA_TABLE_MAX_BYTES): a longer period or a shorter horizon",
            )
    check_target(args.out, "--out")
    return cfg


def _address(text: str) -> int:
    """--hex ADDR: a 4-byte aligned 32-bit address (argparse turns errors into exit 2)."""
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an address: {text!r}") from None
    if not 0 <= value <= 0xFFFFFFFC or value % 4:
        raise argparse.ArgumentTypeError(f"must be a 4-byte aligned 32-bit address, got {text}")
    return value


def _remove_stale(out: Path, written: set[str]) -> None:
    """Delete files of an earlier run that this run did not write (a table that is gone, the
    HEX of other tables), so the folder never mixes two runs. Only our own file names."""
    ours = [
        *out.glob("fa_table_*.[ch]"),
        *out.glob("fa_tables_index.[ch]"),
        out / "fa_tables.hex",
        out / "manifest.json",
    ]
    for path in ours:
        if path.is_file() and path.name not in written:
            path.unlink()


def _ours(out: Path) -> dict[str, bytes]:
    """Our files already in `out` (the names _remove_stale would consider), name -> bytes."""
    if not out.is_dir():
        return {}
    names = [
        *out.glob("fa_table_*.[ch]"),
        *out.glob("fa_tables_index.[ch]"),
        out / "fa_tables.hex",
        out / "manifest.json",
    ]
    return {p.name: p.read_bytes() for p in names if p.is_file()}


def generate(cfg, fmt: str = "f32", numeric_env: dict | None = None) -> tuple[list[codegen.Encoded], dict[str, str]]:
    """Tables of a loaded config, encoded, and the text of every output file.
    `numeric_env` is what the manifest records about the numeric environment."""
    # the notes are diagnostics (contour, error estimates): an unbounded one is written as null
    tables = [dataclasses.replace(t, notes=finite_or_none(t.notes)) for t in pipeline.collect(cfg)]
    with Progress("tables: encoding", len(tables)) as prog:
        encs = []
        for k, t in enumerate(tables):
            encs.append(codegen.encode(t, fmt, cfg.hash))
            prog.step(k + 1)
    codegen.check_set(encs)
    name = Path(cfg.path).name if cfg.path is not None else "<memory>"
    return encs, codegen.render(encs, cfg.hash, name, numeric_env)


def f32_refusal(cfg, exc: Exception) -> str:
    """A table value beyond float32: for the rack arm's tables (the inverse's) the line names the
    setting that made them."""
    if cfg.kind == "rack_arm":
        return f"{exc} (from the inverse on inverse.contour = {cfg.inverse.contour})"
    return str(exc)


def generate_or_refuse(cfg, fmt: str = "f32", numeric_env: dict | None = None):
    """`generate` with the refusals of `flexarm tables` (a lambda above lambda0, a table the
    firmware cannot hold, a joint solve without a solution): one UserError line each."""
    try:
        if cfg.kind == "rack_arm":
            check_firmware_model(cfg)
        return generate(cfg, fmt, numeric_env)
    except codegen.F32RangeError as exc:
        raise UserError(f"tables: {f32_refusal(cfg, exc)}") from None
    except codegen.CodegenError as exc:
        raise UserError(f"tables: {exc}") from None
    except statics.StuckError as exc:
        raise UserError(f"tables: {exc}", EXIT_STUCK) from None
    except UnstableZeroDynamics as exc:
        raise UserError(f"tables: {exc}") from None


def refusal(cfg) -> str | None:
    """Why `flexarm tables` cannot make tables of this config (None when it can); no work."""
    if cfg.kind == "dh_arm":
        return pipeline.joint_refusal(cfg)
    if cfg.kind != "rack_arm":
        return f"{cfg.path}: kind {cfg.kind!r} has no firmware tables (rack_arm or dh_arm with a [schedule])"
    return None


def run(args) -> int:
    pinned = args.numeric_env == "pinned"
    cfg = prepare(args)  # every refusal here, before a child process or any work
    if pinned and not numenv.is_active():
        return numenv.run_pinned(args.argv)
    if pinned:
        try:
            numenv.verify()
        except RuntimeError as exc:
            raise UserError(f"tables: numeric environment: {exc}", code=1) from None
    env = numenv.describe()
    if not pinned:
        env["pinned"] = {}
    encs, files = generate_or_refuse(cfg, args.format, env)
    out = Path(args.out)
    if args.hex is None and _ours(out) == {k: v.encode() for k, v in files.items()}:
        print(f"tables: {args.out} is up to date ({len(files)} files byte-identical, untouched)", file=sys.stderr)
        return 0
    include = FIRMWARE_INCLUDE
    with staged(args.out) as stage:
        for name, text in files.items():
            (stage / name).write_text(text, encoding="utf-8", newline="\n")
        if args.hex is not None:
            try:
                codegen.link_hex(stage, include, args.hex, stage / "fa_tables.hex")
            except codegen.CodegenError as exc:
                raise UserError(f"tables: --hex: {exc}") from None
        written = {p.name for p in stage.iterdir()}
    _remove_stale(Path(args.out), written)
    for e in encs:
        err = ", ".join(f"{x:.3g}" for x in e.max_error)
        src = "stand-in" if e.table.source.startswith("stand-in") else e.table.source
        fmt = "f32" if e.format == codegen.FORMAT_F32 else "q15"
        print(
            f"{e.table.name:<14} {fmt} {e.rows:>6} x {e.cols}  crc 0x{e.crc32:08X}  "
            f"max error [{err}] {','.join(e.table.units)}  ({src})"
        )
    print(
        f"tables: {len(encs)} tables in {args.out}"
        + (f", fa_tables.hex at 0x{args.hex:08X}" if args.hex is not None else ""),
        file=sys.stderr,
    )
    return 0
