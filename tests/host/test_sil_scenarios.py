"""Acceptance of the SIL: the real firmware (build/firmware/flexarm-linux) and the FE plant on
vcan, every acceptance scenario in ONE run of `flexarm sil --scenarios all` (one VM boot
where the kernel has no CAN; several minutes of TCG). The tests assert on the reports it
writes, and recompute the main numbers from signals.csv instead of trusting the report."""

import json
import shutil
import subprocess
import tempfile
import sys
from pathlib import Path

import numpy as np
import pytest

from flexarm import config
from flexarm.sil import report as rep
from flexarm.sil.harness import LATE_START_S
from flexarm.sil.arm import desired_tip
from flexarm import paths

ROOT = paths.ROOT
FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")
DEFAULT = ROOT / "host" / "configs" / "default.toml"
pytestmark = pytest.mark.vm          # the whole module shares one VM boot

REQUIRED = ("bus", "mode", "lambda", "lambda0", "steps", "rms_tip_error_m", "max_tip_error_m",
            "rms_lambda_output_error_m", "peak_voltage_V", "deadline_misses", "frames_lost",
            "rejected_frames", "fault", "real_time_factor", "checks", "truth", "rig_effects")


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


OUT = None                                # set by the fixture: a fresh folder under build/


@pytest.fixture(scope="module")
def sil(build_firmware):
    """Build the firmware, run every scenario once; (exit status, top report, per-run reports).

    The output goes to a folder of its own under build/ (the VM may write only below the
    output's parent), so that two test sessions on one machine do not share it."""
    global OUT
    build_firmware("linux", "plant-node")
    (ROOT / "build").mkdir(exist_ok=True)
    OUT = Path(tempfile.mkdtemp(prefix="sil-test-", dir=ROOT / "build"))
    res = subprocess.run([*FLEXARM, "sil", str(DEFAULT), "--scenarios", "all",
                          "--out", str(OUT)], cwd=ROOT, capture_output=True, text=True, timeout=1500)
    assert (OUT / "report.json").exists(), res.stdout[-3000:] + res.stderr[-3000:]
    top = json.loads((OUT / "report.json").read_text())
    runs = {name: json.loads((OUT / rel).read_text()) for name, rel in top["scenario_reports"].items()}
    yield res, top, runs
    if top["all_pass"]:
        shutil.rmtree(OUT, ignore_errors=True)      # kept when something failed, to look at


def failed(r):
    return [(c["name"], c["value"], c["bound"]) for c in r["checks"] if not c["pass"]]


def signals(name):
    return rep.Signals.from_csv((OUT / name / "signals.csv").read_text())


def test_every_run_reports_the_required_fields_and_files(sil):
    _, top, runs = sil
    assert set(runs) == {"both", "ff", "loop", "unstable", "drop", "stop", "garbage", "realtime", "nosync",
                         "late", "ident", "mismatch-ff", "mismatch"}
    for name, r in runs.items():
        assert all(k in r for k in REQUIRED), name
        if not name.startswith("mismatch"):  # the default runs the design itself but there
            assert r["truth"] == {} and r["rig_effects"] == {}, name
        assert "vcan0" in r["bus"] or "can0" in r["bus"]
        for f in ("signals.csv", "frames.log", "firmware.log", "plot.png"):
            assert (OUT / name / f).stat().st_size > 0, (name, f)
        for c in r["checks"]:
            assert set(c) == {"name", "value", "bound", "pass"}
    assert top["bus_roundtrip"]["frames"] == 100


def test_exit_status_says_whether_every_check_holds(sil):
    res, top, runs = sil
    assert top["all_pass"] == all(not failed(r) for r in runs.values())
    assert (res.returncode == 0) == top["all_pass"]


def test_candump_log_holds_every_frame_of_the_run(sil):
    _, _, runs = sil
    r = runs["ff"]
    lines = (OUT / "ff" / "frames.log").read_text().splitlines()
    ids = [ln.split()[2].split("#")[0] for ln in lines if "#" in ln]
    # per running step: SENSORS (110), SYNC (080), COMMAND (120), STATUS (140)
    for fid in ("110", "080", "120", "140"):
        assert ids.count(fid) >= r["steps"], fid


def test_default_task_feedforward_plus_loop(sil, cfg):
    _, _, runs = sil
    r = runs["both"]
    assert not failed(r), failed(r)
    sig = signals("both")
    err = sig["tip"] - desired_tip(cfg, sig["t"])
    assert np.sqrt(np.mean(err**2)) <= 0.02 * abs(cfg.task.stroke)
    assert r["fault"] is None and r["deadline_misses"] == 0
    assert np.max(np.abs(sig["volts"])) <= cfg.motor.supply_voltage


def test_feedforward_only_and_loop_only_in_the_same_table(sil):
    _, top, runs = sil
    assert [row["scenario"] for row in top["runs"]][:3] == ["both", "ff", "loop"]
    for name in ("ff", "loop"):
        assert runs[name]["mode"] == name and runs[name]["steps"] > 0
        assert not failed(runs[name]), (name, failed(runs[name]))


def test_lambda_above_lambda0_ends_in_divergence_fault_at_zero_volts(sil, cfg):
    _, _, runs = sil
    r = runs["unstable"]
    assert r["lambda"] > r["lambda0"]
    assert r["fault"] == "DIVERGENCE", failed(r)
    sig = signals("unstable")
    k = r["fault_step"]
    assert k <= config.load(DEFAULT).sil.divergence_steps_max
    assert np.all(sig["volts"][k + cfg.sil.fault_zero_steps:] == 0.0)      # ends at 0 V, not saturated
    assert len(sig) == k + 21                                                # and the run ended there
    assert not failed(r)


def test_dropped_sensor_frames(sil):
    _, _, runs = sil
    r = runs["drop"]
    assert r["counters"]["sensors_dropped"] > 0
    assert not failed(r), failed(r)


def test_plant_stopped_mid_run_is_a_sensor_timeout_at_zero_volts(sil, cfg):
    _, _, runs = sil
    r = runs["stop"]
    assert r["fault"] == "SENSOR_TIMEOUT", failed(r)
    stop = int(round(cfg.sil.stop_time / cfg.loop.sample_period))
    assert stop < r["fault_step"]
    sig = signals("stop")
    assert np.all(sig["volts"][r["fault_step"] + cfg.sil.fault_zero_steps:] == 0.0)
    assert not failed(r)


def test_syncs_stopped_mid_run_are_a_watchdog_fault_at_zero_volts(sil, cfg):
    """No SYNC from stop_time on, sensors go on: no step runs, the firmware's watchdog answers
    with the fault and 0 V within its lockstep bound (flexarm-linux: 100 ms)."""
    _, _, runs = sil
    r = runs["nosync"]
    stop = int(round(cfg.sil.stop_time / cfg.loop.sample_period))
    assert r["fault"] == "WATCHDOG", failed(r)
    assert r["fault_step"] == stop
    sig = signals("nosync")
    assert np.max(np.abs(sig["volts"][:stop])) > 0.01               # it was driving
    assert np.all(sig["volts"][stop:] == 0.0)
    silence = r["counters"]["sync_silence_s"]
    assert 0.1 <= silence <= 0.13, silence
    assert not failed(r), failed(r)


def test_garbage_frames_are_counted_and_change_nothing(sil):
    _, _, runs = sil
    r = runs["garbage"]
    c = r["counters"]
    assert c["garbage_injected"] > 0
    assert r["rejected_frames"] >= c["garbage_injected"]
    clean, dirty = signals("both"), signals("garbage")
    assert len(clean) == len(dirty) and np.array_equal(clean["volts"], dirty["volts"])
    assert not failed(r), failed(r)


def test_realtime_run_reports_its_deadline_misses(sil):
    _, _, runs = sil
    r = runs["realtime"]
    assert r["timing"] == "realtime"
    assert isinstance(r["deadline_misses"], int) and r["real_time_factor"] is not None
    assert not failed(r), failed(r)


def test_lockstep_runs_on_the_c_node_garbage_and_realtime_on_python(sil):
    _, _, runs = sil
    for name, r in runs.items():
        want = "python" if name in ("garbage", "realtime", "nosync") else "c"
        assert r["plant_node"] == want, (name, r["plant_node"])
    # garbage (Python node) and both (C node) drive the same firmware with the same plant: the
    # volts are bit-identical (test_garbage_frames_are_counted_and_change_nothing), so the two
    # nodes sent the same SENSORS frames all along; the true tip and lambda-output agree to
    # signals.csv's 9 digits (the C stepper is within 2e-14 of SilArm: test_sil_fast_node.py)
    py, c = signals("garbage"), signals("both")
    for col in ("tip", "y", "base", "strain", "force", "moment"):
        scale = np.max(np.abs(py[col]))
        assert np.max(np.abs(py[col] - c[col])) <= 1e-8 * scale, col
    assert np.array_equal(py["encoder"], c["encoder"])


def test_lockstep_run_does_not_depend_on_when_the_firmware_starts(sil):
    _, _, runs = sil
    r = runs["late"]
    assert not failed(r), failed(r)
    # it did start later: its first answer came after the delay, and later than an undelayed start
    assert r["first_answer_s"] >= LATE_START_S
    assert r["first_answer_s"] >= runs["ff"]["first_answer_s"] + 1.0
    clean, late = signals("both"), signals("late")
    for col in ("volts", "tip", "y", "encoder", "strain", "force", "moment"):
        assert np.array_equal(clean[col], late[col], equal_nan=True), col


def test_ident_run_on_the_bus_is_the_fast_paths_and_identifies_the_arm(sil, cfg, tmp_path, build_firmware):
    """The IDENT scenario: clean, run out to done, the carriage within its bound. Its volts are
    those of the fast lockstep path (the same core compiled as a library, against SilArm instead
    of the C node: equal but where an encoder reading sits on a count's edge), and `flexarm
    identify` of its candump log finds the design arm within the acceptance bounds
    (flexarm.ident.acceptance.BOUNDS)."""
    from flexarm import modes
    from flexarm.commands.tables import generate
    from flexarm.ident import excitation
    from flexarm.sil import lockstep

    _, _, runs = sil
    r = runs["ident"]
    assert not failed(r), failed(r)
    assert r["plant_node"] == "c"
    bus = signals("ident")
    build_firmware("lib")
    encs, _ = generate(cfg)
    fast = lockstep.run(encs, cfg, "ident", excitation.schedule(cfg).end_step + 20).signals
    n = min(len(bus), len(fast))
    assert n >= excitation.schedule(cfg).end_step
    codes = [np.rint(x["volts"][:n] / 1e-3) for x in (bus, fast)]  # the COMMAND's 1 mV codes
    assert np.mean(codes[0] == codes[1]) > 0.999, np.mean(codes[0] == codes[1])
    assert np.mean(bus["encoder"][:n] == fast["encoder"][:n]) > 0.999
    assert np.max(np.abs(codes[0] - codes[1])) <= 10  # a few counts of the hold at most
    out = tmp_path / "id.toml"
    res = subprocess.run([*FLEXARM, "identify", str(OUT / "ident" / "frames.log"), "--config", str(DEFAULT),
                          "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    ident = config.load(out)
    f0 = modes.rack_natural_frequencies(cfg, 2)
    f1 = modes.rack_natural_frequencies(ident, 2)
    assert np.max(np.abs(f1 / f0 - 1)) <= 0.005
    assert abs(ident.payload.mass / cfg.payload.mass - 1) <= 0.05
    kr = (ident.motor.torque_constant / ident.motor.resistance) / (cfg.motor.torque_constant / cfg.motor.resistance)
    assert abs(kr - 1) <= 0.03


def test_mismatch_arm_both_within_the_bound_and_better_than_feedforward(sil, cfg):
    """The default tables against a truth arm of +20 % payload, -8 % K_tau, 0.2 N Coulomb
    friction and one step of sensor latency: the main mode stays within the bound and beats
    feed-forward alone on the same arm (both RMS values recomputed from signals.csv)."""
    _, _, runs = sil
    want = {"payload.mass": 1.2 * cfg.payload.mass, "motor.torque_constant": 0.92 * cfg.motor.torque_constant,
            "rig.coulomb_friction": 0.2, "rig.latency_steps": 1}
    rms = {}
    for name in ("mismatch-ff", "mismatch"):
        r = runs[name]
        assert not failed(r), (name, failed(r))
        assert r["truth"].keys() == want.keys()
        assert all(r["truth"][k] == pytest.approx(v, rel=1e-15) for k, v in want.items())
        assert r["rig_effects"]["coulomb"] == 0.2 and r["rig_effects"]["latency"] == 1
        sig = signals(name)
        err = sig["tip"] - desired_tip(cfg, sig["t"])
        rms[name] = np.sqrt(np.mean(err**2))
        assert rms[name] == pytest.approx(r["rms_tip_error_m"], rel=1e-6)
    assert runs["mismatch"]["mode"] == cfg.sil.mode and runs["mismatch-ff"]["mode"] == "ff"
    assert rms["mismatch"] <= cfg.sil.tip_rms_bound * abs(cfg.task.stroke)
    assert rms["mismatch"] < rms["mismatch-ff"]
