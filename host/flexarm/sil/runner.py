"""`flexarm sil` end to end: prepare the builds on the host, run the scenarios on a bus, report.

Two halves, so that one VM boot runs everything:

* `prepare` (host): for every lambda the scenarios need, a config, its tables and a firmware
  build (the config's own lambda uses `tables/` and the firmware of `make sil` when they match
  the config; other lambdas get `flexarm tables` + `make -C firmware linux` into the output's
  `prep/` folder). Writes `plan.json`.
* `execute` (on the bus, natively or inside the VM): runs each scenario of the plan, writes
  one folder per scenario (report.json, signals.csv, frames.log, firmware.log, plot.png) and
  the top-level report.json and summary.txt.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from .. import config
from ..paths import FIRMWARE_LINUX, ROOT, TABLES
from . import bus as sbus
from . import checks, fast_node, vm
from . import report as rep
from . import tables as tbl
from .arm import SilArm
from .harness import Firmware, Scenario, run_scenario, scenario_steps, scenarios, sil_settings

__all__ = [
    "DEFAULT_TABLES",
    "FLEXARM",
    "DEFAULT_FIRMWARE",
    "dump_toml",
    "config_for_lambda",
    "lam_tag",
    "build_firmware",
    "prepare",
    "PLANT_NODES",
    "scenario_plant",
    "split_name",
    "plant_node_command",
    "execute",
    "run",
    "finish",
    "consistency",
]

DEFAULT_TABLES = TABLES
# The CLI by import (under `python -m flexarm.cli` its UserError would be another class).
FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")
DEFAULT_FIRMWARE = FIRMWARE_LINUX


# ---------------------------------------------------------------------------------------------
# Configs for other lambdas.


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table ([robust]'s vary and its distributions)
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def dump_toml(data: dict) -> str:
    """A validated config (kind + flat sections, or arrays of sections) back as TOML."""
    lines = [f"kind = {_toml_value(data['kind'])}"]
    for name, body in data.items():
        if name == "kind":
            continue
        tables = body if isinstance(body, list) else [body]
        for t in tables:
            lines += ["", f"[[{name}]]" if isinstance(body, list) else f"[{name}]"]
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


def config_for_lambda(cfg, lam: float) -> dict:
    """The config with the loop's lambda set to `lam` (allow_unstable when it differs)."""
    d = cfg.to_dict()
    if abs(lam - d["loop"]["lambda"]) > 0:
        d["loop"]["lambda"] = float(lam)
        d["loop"]["allow_unstable"] = True
    return d


def lam_tag(lam: float) -> str:
    return f"lambda_{lam:.4f}".replace(".", "p")


# ---------------------------------------------------------------------------------------------
# Host side.


def _run(cmd: list[str], what: str) -> None:
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stdout + res.stderr).strip().splitlines()[-15:]
        raise RuntimeError(f"{what} failed ({shlex.join(cmd)}):\n" + "\n".join(tail))


def build_firmware(tables_dir: Path, build_dir: Path) -> Path:
    """The Linux firmware linked with the tables of `tables_dir` (make -C firmware linux).

    The firmware Makefile links $(HOST_TABLES) and finds their headers on the include path:
    both are pointed at `tables_dir` (its -I comes first, through CFLAGS)."""
    tables_dir, build_dir = Path(tables_dir).resolve(), Path(build_dir).resolve()
    sources = " ".join(str(p) for p in sorted(tables_dir.glob("*.c")))
    _run(
        [
            "make",
            "--no-print-directory",
            "-C",
            str(ROOT / "firmware"),
            "linux",
            f"BUILD={build_dir}",
            f"HOST_TABLES={sources}",
            f"CFLAGS=-O2 -g -I{tables_dir}",
        ],
        "firmware build",
    )
    exe = build_dir / "flexarm-linux"
    if not exe.exists():
        raise RuntimeError(f"firmware build wrote no {exe}")
    return exe


def prepare(
    cfg_path: Path,
    names: list[str],
    out: Path,
    custom: dict | None = None,
    firmware: Path | None = None,
    duration: float | None = None,
    plant_node: str = "auto",
    truth: dict | None = None,
) -> Path:
    """Configs, tables and firmware builds for the scenarios; returns the plan's path. `truth`:
    the overrides of the arm the plant runs (the config's own [truth] and a --truth file's).

    The config is copied into the plan's folder first: the runs use that copy, whatever
    happens to the file meanwhile."""
    prep = out / "prep"
    prep.mkdir(parents=True, exist_ok=True)
    snapshot = prep / "config.toml"
    snapshot.write_bytes(Path(cfg_path).read_bytes())
    cfg_path = snapshot
    cfg = config.load(cfg_path)
    all_sc = scenarios(cfg)
    if plant_node not in PLANT_NODES:
        raise ValueError(f"plant node: one of {', '.join(PLANT_NODES)}, not {plant_node!r}")
    chosen = [all_sc[split_name(n)[0]] for n in names]
    if custom is not None:
        chosen = [
            Scenario(
                "run", custom["mode"], custom["timing"], custom.get("lam"), doc="one run as asked on the command line"
            )
        ]
    builds = {}
    for sc in chosen:
        lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
        tag = lam_tag(lam)
        if tag in builds:
            continue
        own = abs(lam - cfg.loop["lambda"]) == 0
        tables_ok = (
            own
            and (DEFAULT_TABLES / "manifest.json").exists()
            and tbl.manifest(DEFAULT_TABLES)["config_hash"] == cfg.hash
        )
        if own and tables_ok and (firmware or DEFAULT_FIRMWARE).exists():
            builds[tag] = {
                "lambda": lam,
                "config": str(Path(cfg_path).resolve()),
                "tables": str(DEFAULT_TABLES),
                "firmware": [str(firmware or DEFAULT_FIRMWARE)],
            }
            continue
        d = prep / tag
        d.mkdir(parents=True, exist_ok=True)
        cfile = d / "config.toml"
        cfile.write_text(dump_toml(config_for_lambda(cfg, lam)))
        config.load(cfile)  # the derived config must validate
        _run([*FLEXARM, "tables", str(cfile), "--out", str(d / "tables")], f"tables for lambda = {lam}")
        exe = build_firmware(d / "tables", d / "firmware")
        builds[tag] = {"lambda": lam, "config": str(cfile), "tables": str(d / "tables"), "firmware": [str(exe)]}
    plan = {
        "config": str(Path(cfg_path).resolve()),
        "scenarios": list(names) if custom is None else ["run"],
        "custom": custom,
        "duration": duration,
        "builds": builds,
        "plant_node": plant_node,
        "truth": dict(truth) if truth is not None else cfg.truth_table,
    }
    path = prep / "plan.json"
    path.write_text(json.dumps(plan, indent=2) + "\n")
    return path


# ---------------------------------------------------------------------------------------------
# On the bus.


def _consistency(cfg, build: dict, model: dict, heartbeat: dict | None) -> dict:
    """`consistency` of a build (its tables' manifest gives their config hash)."""
    return consistency(cfg, tbl.manifest(build["tables"])["config_hash"], model, heartbeat)


def consistency(cfg, h: str, model: dict, heartbeat: dict | None) -> dict:
    """Facts that must hold for the run to mean anything: name -> (value, bound, pass). `h`:
    the config hash the tables were made with (hex). The firmware must carry the design's
    scales (`cfg`); a truth's plant may differ on purpose."""
    from ..inversion.firmware import encoder_m_per_count

    hb_want = bytes.fromhex(h)[0] | bytes.fromhex(h)[1] << 8
    hb = int(heartbeat["hb_config_hash"]) if heartbeat else None

    def rel(a, b):
        return abs(a - b) <= 1e-6 * max(abs(a), abs(b))

    enc, strain = float(model["encoder_m_per_count"]), float(model["strain_per_unit"])
    want_enc, want_strain = float(encoder_m_per_count(cfg)), float(cfg.loop.strain_per_count)
    return {
        "tables made from this config (hash)": (h[:16], cfg.hash[:16], h == cfg.hash),
        "firmware runs these tables (heartbeat hash)": (hb, hb_want, hb == hb_want),
        "encoder scale firmware = config (m/count)": (enc, want_enc, rel(enc, want_enc)),
        "strain scale firmware = config (per count)": (strain, want_strain, rel(strain, want_strain)),
        "supply firmware = config (V)": (
            float(model["supply_V"]),
            cfg.motor.supply_voltage,
            rel(float(model["supply_V"]), cfg.motor.supply_voltage),
        ),
    }


PLANT_NODES = ("auto", "c", "python")


def scenario_plant(cfg, truth: dict | None, lam: float) -> SilArm:
    """The plant of a run: the arm of the design `cfg` (tables, firmware, checks) with the
    plan's truth applied (the config's own [truth] and a --truth file's), at lambda `lam`."""
    return SilArm(config.truth_config(cfg, truth), lam)


def split_name(name: str) -> tuple[str, str | None]:
    """ "ff@python" -> ("ff", "python"): a scenario run on a given plant node (side by side)."""
    base, _, node = name.partition("@")
    if node and node not in PLANT_NODES:
        raise ValueError(f"{name}: plant node is one of {', '.join(PLANT_NODES)}")
    return base, node or None


def _scenario_list(plan: dict, cfg) -> list[tuple[Scenario, str]]:
    """(scenario, plant node) per run of the plan."""
    default = plan.get("plant_node") or "auto"
    if plan.get("custom"):
        c = plan["custom"]
        return [
            (Scenario("run", c["mode"], c["timing"], c.get("lam"), doc="one run as asked on the command line"), default)
        ]
    all_sc = scenarios(cfg)
    out = []
    for name in plan["scenarios"]:
        base, node = split_name(name)
        out.append((replace(all_sc[base], name=name), node or default))
    return out


def plant_node_command(choice: str, sc: Scenario, in_vm: bool) -> tuple | None:
    """The C node's command for this run, or None for the Python node. auto: C where it runs
    the scenario and is built; c: C where it runs the scenario (else Python), built or fail."""
    if choice == "python" or not fast_node.eligible(sc):
        return None
    if not fast_node.available():
        if choice == "c":
            raise FileNotFoundError(f"{fast_node.EXECUTABLE} not built (make -C firmware plant-node)")
        return None
    # In the VM the node shares the one virtual CPU with the firmware: at the firmware's
    # real-time priority each of them runs until it waits for the other (one switch per side
    # per step instead of one per frame).
    return (*(("chrt", "-f", "50") if in_vm else ()), str(fast_node.EXECUTABLE))


def execute(plan_path: Path, iface: str, out: Path, in_vm: bool, echo=print) -> int:
    """Run the plan's scenarios on `iface`; write every report; 0 when every check holds."""
    plan = json.loads(Path(plan_path).read_text())
    cfg = config.load(plan["config"])
    clock = sil_settings(cfg)["vm_clock"]
    bus = (
        f"{iface} (VM: virtme-ng, vcan, TCG, clock {'icount 1 ns/insn' if clock == 'icount' else 'host'})"
        if in_vm
        else f"{iface} (native)"
    )
    if iface.startswith("virtual:"):
        bus = f"{iface} (python-can in-process virtual bus)"
    main_mode = sil_settings(cfg)["mode"]
    reports: list[dict] = []
    nominal: dict[str, dict] = {}
    out.mkdir(parents=True, exist_ok=True)
    probe = sbus.roundtrip(iface, 100)  # the bus works end to end before any run
    echo(
        f"sil: bus {iface}: python-can round trip median {1e3 * probe['median_s']:.3f} ms, "
        f"max {1e3 * probe['max_s']:.3f} ms over {probe['frames']} frames"
    )
    for sc, node_choice in _scenario_list(plan, cfg):
        lam = cfg.loop["lambda"] if sc.lam is None else sc.lam
        build = plan["builds"][lam_tag(lam)]
        cfg_s = config.load(build["config"])
        model = tbl.read_model(build["tables"])
        y_ref = tbl.read_table(build["tables"], "y_ref")
        correction = tbl.read_table(build["tables"], "correction")
        plant = scenario_plant(cfg_s, {**(plan.get("truth") or {}), **dict(sc.truth)}, lam)
        arm_cfg = plant.cfg
        if plan.get("custom") and lam > model["lambda0"] > 0:
            sc = replace(sc, expect="divergence")
        d = out / sc.name
        echo(f"sil: start {sc.name}")
        t0 = time.monotonic()
        # In the VM the firmware runs at real-time priority (SCHED_FIFO): on the rig it has
        # its own MCU, here it shares one virtual CPU with the plant and the logger.
        prefix = ("chrt", "-f", "50") if in_vm else ()
        # On the host clock a TCG guest misses deadlines whatever the code does: count them,
        # do not fault on them (the firmware's option for real-time runs on a loaded host).
        rt_args = ("--deadline-misses", "0") if in_vm and clock == "host" else ()
        run = run_scenario(
            sc,
            cfg_s,
            Firmware(prefix + tuple(build["firmware"]), rt_args),
            iface,
            plant,
            d,
            duration=plan.get("duration"),
            plant_node=plant_node_command(node_choice, sc, in_vm),
            echo=lambda text, name=sc.name: echo(f"sil: {text} {name}"),
        )
        sig = checks.signals(run, cfg_s, y_ref, correction)
        ctx = {
            "bus": bus,
            "vm": in_vm,
            "lambda": lam,
            "lambda0": float(model["lambda0"]),
            "plant_modes_hz": plant.modes_hz(4),
            "consistency": _consistency(cfg_s, build, model, run.heartbeat),
            "ident_travel_max": float(model["ident_travel_max"]),
        }
        nom = nominal.get(sc.mode) if sc.expect in ("drop", "garbage", "late") else None
        if sc.expect == "mismatch":  # judged against feed-forward alone on the same arm
            nom = nominal.get("mismatch-ff")
        r = checks.evaluate(run, cfg_s, sig, ctx, nom, scenario_steps(cfg_s, sc, plan.get("duration")))
        r["files"] = {"signals": "signals.csv", "frames": "frames.log", "firmware": "firmware.log", "plot": "plot.png"}
        r["sample_period_s"] = cfg_s.loop.sample_period
        r["plant_node"] = run.plant_node
        r["truth"] = dict(arm_cfg.overrides)  # what the plant's arm has that the design has not
        r["rig_effects"] = plant.effects.active()
        (d / "signals.csv").write_text(sig.to_csv())
        rep.write_json(d / "report.json", r)
        if sc.expect == "nominal" and sc.timing == "lockstep" and sc.mode not in nominal:
            nominal[sc.mode] = {
                **r,
                "_volts": sig["volts"].copy() if len(sig) else None,
                "_tip": sig["tip"].copy() if len(sig) else None,
            }
        if sc.expect == "mismatch-ff":
            nominal["mismatch-ff"] = r
        reports.append(r)
        ok = checks.passed(r)
        echo(
            f"sil: {sc.name}: {'pass' if ok else 'FAIL'} ({len(run.records)} steps, "
            f"{time.monotonic() - t0:.1f} s)"
            + ("" if ok else "; failed: " + ", ".join(c["name"] for c in r["checks"] if not c["pass"]))
        )
    return write_top(out, reports, main_mode, plan.get("truth"), echo, {"bus_roundtrip": probe})


def write_top(out: Path, reports: list[dict], main_mode: str, truth: dict | None, echo, extra=None) -> int:
    """OUT/report.json (the main run's report, a row per run, all_pass) and summary.txt, on a
    bus or in process; 0 when every check of every run holds, else 1."""
    primary = next((r for r in reports if r["scenario"] == main_mode), reports[0])
    top = {
        **primary,
        "runs": [
            {k: r.get(k) for k, _ in rep.TABLE_COLUMNS if k != "pass"} | {"pass": checks.passed(r)} for r in reports
        ],
        "all_pass": all(checks.passed(r) for r in reports),
    }
    top["scenario_reports"] = {r["scenario"]: f"{r['scenario']}/report.json" for r in reports}
    top.update(extra or {})
    rep.write_json(out / "report.json", top)
    table = rep.summary_table(reports)
    if truth:  # the runs were against another arm than the tables'
        table = "truth: " + ", ".join(f"{k} = {v!r}" for k, v in truth.items()) + "\n" + table
    (out / "summary.txt").write_text(table + "\n")
    echo(table)
    return 0 if top["all_pass"] else 1


# ---------------------------------------------------------------------------------------------
# Where the bus comes from.


def run(
    cfg_path: Path,
    names: list[str],
    out: Path,
    bus: str | None = None,
    custom: dict | None = None,
    firmware: Path | None = None,
    duration: float | None = None,
    echo=print,
    plant_node: str = "auto",
    truth: dict | None = None,
    plot: bool = True,
) -> int:
    """Prepare on the host, then execute natively or in a throwaway VM. Exit status. `plot`:
    write each run's plot.png."""
    cfg = config.load(cfg_path)
    s = sil_settings(cfg)
    out = Path(out).resolve()
    if bus is not None and not bus.startswith("virtual:") and vm.native_interface(bus) is None:
        raise ValueError(
            f"--bus {bus}: no such CAN interface up on this kernel (have: {', '.join(vm.can_interfaces()) or 'none'})"
        )
    iface = bus or vm.native_interface()
    for stale in (out / "report.json", out / "summary.txt"):
        stale.unlink(missing_ok=True)
    plan = prepare(Path(cfg_path), names, out, custom, firmware, duration, plant_node, truth)
    if iface is not None:
        rc = execute(plan, iface, out, in_vm=False, echo=echo)
        finish(out, plot=plot)
        return rc
    echo(
        f"sil: no CAN on this kernel: booting a throwaway VM (virtme-ng, TCG, {s['vm_cpus']} CPU, "
        f"{s['vm_memory']} MiB) with vcan0"
    )
    cmd = [sys.executable, "-m", "flexarm.sil.inside", str(plan), str(out)]
    marks: dict[str, float] = {}

    def on_line(line: str) -> None:
        words = line.split()
        if len(words) >= 3 and words[0] == "sil:":
            if words[1] in ("start", "loop-begin", "loop-end"):
                marks[f"{words[1]}:{words[2]}"] = time.monotonic()
                return
            marks[f"end:{words[1].rstrip(':')}"] = time.monotonic()
            echo(line)

    res = vm.run_in_vm(
        cmd,
        rwdir=out.parent,
        cwd=ROOT,
        cpus=s["vm_cpus"],
        memory=f"{s['vm_memory']}M",
        echo=on_line,
        qemu_opts=vm.ICOUNT if s["vm_clock"] == "icount" else None,
    )
    (out / "vm-console.log").write_text(res.output)
    if not (out / "report.json").exists():
        raise RuntimeError(f"the VM run wrote no report (exit {res.returncode}); see {out / 'vm-console.log'}")
    echo(f"sil: VM boot and run {res.boot_and_run_s:.0f} s (host wall clock)")
    finish(out, marks, plot=plot)
    echo((out / "summary.txt").read_text().rstrip())
    return res.returncode


def finish(out: Path, marks: dict | None = None, plot: bool = True) -> None:
    """Host side after the runs: PNG plots from signals.csv (unless not `plot`), and for a VM
    run the host's wall time per scenario beside the guest's (instruction-counted) time."""
    top = json.loads((out / "report.json").read_text())
    for name, rel in top.get("scenario_reports", {}).items():
        path = out / rel
        r = json.loads(path.read_text())
        if marks and f"start:{name}" in marks and f"end:{name}" in marks:
            wall = marks[f"end:{name}"] - marks[f"start:{name}"]
            r["host_wall_s"] = wall  # the whole scenario: start-up, hand-shake, run
            r["host_real_time_factor"] = r["steps"] * r["sample_period_s"] / wall if wall > 0 else None
            if f"loop-begin:{name}" in marks and f"loop-end:{name}" in marks:
                # the task's steps alone (START to the end of the task), the lockstep RTF
                loop = marks[f"loop-end:{name}"] - marks[f"loop-begin:{name}"]
                r["host_loop_wall_s"] = loop
                r["host_loop_real_time_factor"] = r["steps"] * r["sample_period_s"] / loop if loop > 0 else None
            rep.write_json(path, r)
        if not plot and "plot" in r.get("files", {}):  # the report lists only what is there
            del r["files"]["plot"]
            rep.write_json(path, r)
        csv_path = path.parent / "signals.csv"
        sig = rep.Signals.from_csv(csv_path.read_text()) if plot else None
        if sig is not None and len(sig):
            rep.plot(
                path.parent / "plot.png",
                sig,
                f"SIL {name}: mode {r['mode']}, lambda {r['lambda']:g}, {r['timing']}, {r['bus']}",
            )
        for row in top["runs"]:
            if row["scenario"] == name and "host_wall_s" in r:
                row["host_wall_s"] = r["host_wall_s"]
                row["host_loop_real_time_factor"] = r.get("host_loop_real_time_factor")
    rep.write_json(out / "report.json", top)
