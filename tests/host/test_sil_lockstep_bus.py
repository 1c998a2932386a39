"""`flexarm sil --bus lockstep`: the scenarios in process (host/flexarm/sil/inprocess.py, docs/sil.md).

The main runs on the default arm are checked against an independent path: `flexarm robust`'s
runner (robust/runner.py), the same compiled core driven by its own C hand-shake
(firmware/sil/lockstep_run.c) against the C plant stepper (firmware/sil/plant_step.c), where
this path has the Python plant node, the harness's hand-shake and SilArm. The figures the summary
prints (RMS and largest tip error to 4 digits, peak volts to 3) must be the same, and so must
every step's volts: the two plants agree to ~1e-14 relative (test_sil_fast_node.py), far inside
half a COMMAND code (0.5 mV), so no code may differ. Bad combinations are refused with one line,
exit 2, nothing written.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from flexarm import config
from flexarm.paths import CONFIGS, DEFAULT_CONFIG
from flexarm.sil import inprocess
from flexarm.sil import report as rep

MAIN = ("both", "ff", "loop")


@pytest.fixture(scope="module")
def lockstep_main(tmp_path_factory, hostile, lockstep_lib):
    out = tmp_path_factory.mktemp("lockstep") / "out"
    argv = [
        "sil",
        str(DEFAULT_CONFIG),
        "--bus",
        "lockstep",
        "--scenarios",
        "main",
        "--out",
        str(out),
    ]
    rc, stdout, err, _ = hostile.run_in_process(argv)
    return rc, stdout, err, out


@pytest.fixture(scope="module")
def robust_main(build_firmware, default_cfg, default_tables):
    build_firmware("robust-lib")
    from flexarm.robust import runner
    from flexarm.sil.arm import SilArm

    ts = runner.TableSet(default_tables)
    return {m: runner.run_arm(default_cfg, ts, SilArm(default_cfg), m, traces=True) for m in MAIN}


def test_main_runs_pass_with_every_file(lockstep_main):
    rc, stdout, err, out = lockstep_main
    assert rc == 0, err
    top = json.loads((out / "report.json").read_text())
    assert top["all_pass"] and [r["scenario"] for r in top["runs"]] == list(MAIN)
    assert (out / "summary.txt").read_text().strip() in stdout
    for name in MAIN:
        for f in ("report.json", "signals.csv", "frames.log", "plot.png"):
            assert (out / name / f).is_file(), (name, f)
        r = json.loads((out / name / "report.json").read_text())
        assert r["bus"].startswith("lockstep") and r["plant_node"] == "python"
        assert all(c["pass"] for c in r["checks"])
        # the consistency checks ran: the firmware's heartbeat carries the tables' hash
        assert any(c["name"].startswith("firmware runs these tables") for c in r["checks"])


@pytest.mark.parametrize("mode", MAIN)
def test_figures_equal_the_robust_runners(lockstep_main, robust_main, mode):
    out = lockstep_main[3]
    r = json.loads((out / mode / "report.json").read_text())
    a = robust_main[mode]
    assert a.fault is None and r["fault"] is None
    assert r["steps"] == a.steps
    printed = {
        "rms_tip_error_m": ".3e",
        "max_tip_error_m": ".3e",
        "peak_voltage_V": ".2f",
    }  # rep.TABLE_COLUMNS
    for key, f in printed.items():
        assert format(r[key], f) == format(getattr(a, key), f), (
            key,
            r[key],
            getattr(a, key),
        )
    sig = rep.Signals.from_csv((out / mode / "signals.csv").read_text())
    # signals.csv keeps 9 significant digits: a COMMAND code (1 mV) apart would show as 1e-3
    assert np.max(np.abs(sig["volts"] - a.volts)) <= 1e-9 * max(1.0, float(np.max(np.abs(a.volts))))
    assert np.max(np.abs(sig["tip"] - a.tip)) <= 1e-8 * float(np.max(np.abs(a.tip)))


def test_frames_log_is_the_bus_traffic(lockstep_main):
    """One SYNC per step and a COMMAND and STATUS for each, in candump's format."""
    _, _, _, out = lockstep_main
    lines = (out / "ff" / "frames.log").read_text().splitlines()
    ids = [ln.split()[2].split("#")[0] for ln in lines]
    assert all(ln.startswith("(") and " vcan0 " in ln for ln in lines)
    from flexarm.sil.codec import Codec

    db = Codec(1.0).db
    sync, command, status = (f"{db.get_message_by_name(n).frame_id:03X}" for n in ("SYNC", "COMMAND", "STATUS"))
    assert ids.count(sync) == ids.count(command) == ids.count(status) > 3000


def _refused(hostile, tmp_path, args, phrase, cfg=DEFAULT_CONFIG):
    out = tmp_path / "out"
    rc, _, err, _ = hostile.run_in_process(["sil", str(cfg), "--bus", "lockstep", *args, "--out", str(out)])
    hostile.assert_one_line_naming_a_field(rc, err)
    assert phrase in err, err
    assert not out.exists()


@pytest.mark.parametrize("name", sorted(inprocess.REFUSED))
def test_scenarios_that_need_a_bus_are_refused_by_name(hostile, tmp_path, lockstep_lib, name):
    _refused(
        hostile,
        tmp_path,
        ["--scenarios", f"ff,{name}"],
        f"scenario {name!r} needs a CAN bus",
    )


@pytest.mark.parametrize(
    "args, phrase",
    [
        (["--scenarios", "ff@c"], "no @node"),
        (["--scenarios", "ff@python"], "no @node"),
        (["--realtime"], "runs in lockstep only"),
        (["--plant-node", "c"], "leave out --plant-node c"),
        (["--firmware", str(DEFAULT_CONFIG)], "leave out --firmware"),
    ],
)
def test_bad_combinations_are_refused(hostile, tmp_path, lockstep_lib, args, phrase):
    _refused(hostile, tmp_path, args, phrase)


@pytest.mark.parametrize("name", ["bicchi_3dof.toml", "bicchi_5dof.toml"])
def test_the_serial_arm_runs_in_process_and_passes(hostile, tmp_path, lockstep_lib, name):
    """The serial arm's four scenarios on its controller in process: the checks are its
    acceptance (set-points = the stored rows, the base-wrench error against `flexarm correct`
    and the paper's Tables 1.a / 2.a, stop and drop held), as on the bus."""
    from flexarm import protocol
    from flexarm.sil import serial

    out = tmp_path / "out"
    rc, _, err, _ = hostile.run_in_process(["sil", str(CONFIGS / name), "--bus", "lockstep", "--out", str(out)])
    assert rc == 0, err
    top = json.loads((out / "report.json").read_text())
    assert top["all_pass"] and [r["scenario"] for r in top["runs"]] == list(serial.SCENARIOS)
    cfg = config.load(CONFIGS / name)
    sp = f" {protocol.frame_id('JOINT_SETPOINT'):03X}#"
    for r in top["runs"]:
        assert r["bus"].startswith("lockstep") and all(c["pass"] for c in r["checks"]), r["scenario"]
        records = json.loads((out / r["scenario"] / "records.json").read_text())
        assert len(records) == r["steps"]
        # one set-point per joint per step on the bus (and the armed steps' before the run)
        frames = (out / r["scenario"] / "frames.log").read_text()
        assert frames.count(sp) >= len(cfg.joint) * len(records)


def test_the_serial_arm_refuses_what_it_cannot_run(hostile, tmp_path, lockstep_lib):
    _refused(
        hostile,
        tmp_path,
        ["--mode", "ff"],
        "leave out --mode",
        CONFIGS / "bicchi_3dof.toml",
    )
    _refused(
        hostile,
        tmp_path,
        ["--scenarios", "warp"],
        "unknown serial-arm scenario",
        CONFIGS / "bicchi_3dof.toml",
    )


def test_all_runs_the_in_process_ones_and_says_which_it_left_out(tmp_path, lockstep_lib, capsys):
    from flexarm import cli
    from flexarm.sil import harness

    out = tmp_path / "out"
    argv = [
        "sil",
        str(DEFAULT_CONFIG),
        "--bus",
        "lockstep",
        "--scenarios",
        "all",
        "--out",
        str(out),
    ]
    args = cli.build_parser().parse_args(argv)
    _, names, custom, _ = args.prepare(args)
    known = list(harness.scenarios(config.load(DEFAULT_CONFIG)))
    left = [n for n in known if n in inprocess.REFUSED]
    assert custom is None and names == [n for n in known if n not in left] == list(inprocess.IN_PROCESS)
    assert sorted(left) == sorted(inprocess.REFUSED)
    assert f"left out {', '.join(left)} (they need a CAN bus)" in capsys.readouterr().out
    assert not out.exists()


def test_the_serial_controller_checks_its_joint_set(lockstep_lib):
    """The in-process port boots through the controller's own check: a flipped CRC is refused."""
    import dataclasses

    from flexarm.commands.tables import generate
    from flexarm.sil import lockstep

    encs, _ = generate(config.load(CONFIGS / "bicchi_3dof.toml"))
    assert lockstep.SarmCore(encs).reason == "none"
    bad = [dataclasses.replace(encs[0], crc32=encs[0].crc32 ^ 1), *encs[1:]]
    assert lockstep.SarmCore(bad).reason == "crc"
