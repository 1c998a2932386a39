"""The hostile and careless inputs of the safety review, one regression test each: every one is
refused with one line naming the field (exit 2) before any work, or runs to finite results.
Also: the bounds taken from the DBC and the firmware, the float32 range of the tables, the
bounded grids, --out checked first, SIGTERM cleaning up like Ctrl-C, the [sil] bounds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest

from flexarm import codegen, config, paths, protocol

ROOT = paths.ROOT
CONFIGS = paths.CONFIGS
FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")


# ---------------------------------------------------------------------------------------------
# No traceback: the review's examples.


def test_kind_that_is_a_list_is_one_line_not_a_type_error(tmp_path, hostile):
    d = hostile.base()
    d["kind"] = ["rack_arm"]
    hostile.refused(tmp_path, d, "check", "kind", process=True)


@pytest.mark.parametrize("command", ["tables", "sil", "invert", "lambda", "simulate"])
@pytest.mark.parametrize("name", ["bicchi_3dof.toml", "deluca_uniform.toml"])
def test_a_command_refuses_a_kind_it_does_not_take_by_the_kind_field(command, name, tmp_path, hostile):
    if (
        config.load(CONFIGS / name).kind
        in {
            "tables": ("dh_arm",),  # a dh_arm with a schedule: the joint set (test_tables_joint)
            "sil": ("dh_arm",),  # the serial arm (test_sil_serial)
            "invert": (),
            "lambda": ("spring_link",),
            "simulate": ("spring_link",),
        }[command]
    ):
        pytest.skip("the command takes this kind")
    err = hostile.refused(tmp_path, hostile.base(name), command, "kind")
    assert f"flexarm {command} takes a" in err


@pytest.mark.parametrize(
    "name, key, value, where",
    [
        ("default.toml", "inverse__hosono_a", 1e4, "inverse.hosono_a"),
        ("default.toml", "inverse__sample_period", 5e-324, "inverse.sample_period"),
        ("default.toml", "loop__sample_period", 5e-324, "loop.sample_period"),
        ("default.toml", "beam__youngs_modulus", 1e300, "beam.youngs_modulus"),
        ("default.toml", "beam__thickness", 1e-12, "beam.thickness"),
        ("default.toml", "drive__compliance", 1e300, "drive.compliance"),
        ("default.toml", "inverse__terms", 10**12, "inverse.terms"),
        ("default.toml", "inverse__bandwidth", 1e9, "inverse.bandwidth"),
        ("deluca_uniform.toml", "loop__sample_period", 5e-324, "loop.sample_period"),
        ("bicchi_3dof.toml", "joint__0__bending_stiffness_z", 1e-300, "joint[0].bending_stiffness_z"),
        ("bicchi_3dof.toml", "joint__0__compliance", 1e300, "joint[0].compliance"),
        ("bicchi_5dof.toml", "schedule__sample_period", 5e-324, "schedule.sample_period"),
        # bounded work of correct: the Bicchi method's steps, the schedule's samples and steps
        ("bicchi_5dof.toml", "solver__bicchi_max_iterations", 10**6, "solver.bicchi_max_iterations"),
        ("bicchi_5dof.toml", "schedule__sample_period", 1e-5, "schedule.sample_period"),  # 100001 samples
        ("bicchi_5dof.toml", "schedule__sample_period", 1e-4, "schedule.sample_period"),  # x 20 iterations
        # found by the deep property run: the observer's Riccati equation failed (LinAlgError)
        ("default.toml", "loop__kalman_modal_noise", 474264.2911536267, "loop.kalman_modal_noise"),
    ],
)
def test_values_that_broke_the_mathematics_are_refused_by_every_command(name, key, value, where, tmp_path, hostile):
    data = hostile.changed(name, **{key: value})
    kind = data["kind"]
    for command, kinds in hostile.KINDS.items():
        if kind in kinds and "TRUTH" not in hostile.COMMANDS[command]:
            hostile.refused(tmp_path, data, command, where)


@pytest.mark.parametrize("command", ["invert", "tables", "simulate", "lambda", "sil"])
def test_out_naming_a_file_is_refused_before_any_work(command, tmp_path, monkeypatch, hostile):
    """Nothing is computed: the functions that do the work fail the test if they are reached."""
    from flexarm import beam, pipeline
    from flexarm.inversion import report
    from flexarm.sil import runner

    def never(*a, **k):
        raise AssertionError("the work started before --out was checked")

    for mod, name in ((beam, "inverse_dynamics"), (pipeline, "collect"), (report, "report"), (runner, "run")):
        monkeypatch.setattr(mod, name, never)
    out = tmp_path / "a_file"
    out.write_text("keep me")
    argv = [
        a if a != str(tmp_path / "out") else str(out)
        for a in hostile.argv_for(command, CONFIGS / "default.toml", tmp_path / "out")
    ]
    rc, _, err, _ = hostile.run_in_process(argv)
    hostile.assert_one_line_naming_a_field(rc, err)
    assert "--out" in err and "is not a directory" in err
    assert out.read_text() == "keep me"


def test_out_below_a_file_and_figures_dir_are_checked_too(tmp_path, hostile):
    f = tmp_path / "f"
    f.write_text("")
    rc, _, err, _ = hostile.run_in_process(["tables", str(CONFIGS / "default.toml"), "--out", str(f / "sub")])
    assert rc == 2 and "--out" in err and "not a directory" in err
    rc, _, err, _ = hostile.run_in_process(
        ["invert", str(CONFIGS / "default.toml"), "--out", str(tmp_path / "o"), "--figures", "--figures-dir", str(f)],
        prepare_only=True,
    )
    assert rc == 2 and "--figures-dir" in err


# ---------------------------------------------------------------------------------------------
# The rig, the truth and the serial arm under the same rules.


def _rig(hostile, **rig):
    d = hostile.base()
    d["rig"] = rig
    return d


def test_friction_the_drive_cannot_break_away_is_refused_in_the_config_and_in_a_truth(tmp_path, hostile):
    """Breakaway friction above the stall force K_tau supply / (R r_1) (60 N on the default
    arm): the carriage could never move. Refused in [rig] by every command, and in a --truth."""
    d = hostile.base()
    d["rig"] = {"coulomb_friction": 50.0, "static_friction_ratio": 1.25}  # 62.5 N
    for command in ("check", "tables", "invert", "simulate", "sil", "lambda"):
        hostile.refused(tmp_path, d, command, "rig.coulomb_friction")
    d["rig"]["static_friction_ratio"] = 1.15  # 57.5 N: below the stall force, accepted
    config.validate(d)
    truth = tmp_path / "truth.toml"
    truth.write_text('[truth]\n"rig.coulomb_friction" = 50.0\n"rig.static_friction_ratio" = 1.25\n')
    for command in ("simulate --truth", "sil --truth"):
        cfg, out = hostile.write(tmp_path, hostile.base()), tmp_path / "out"
        rc, _, err, _ = hostile.run_in_process(hostile.argv_for(command, cfg, out, truth=truth))
        hostile.assert_one_line_naming_a_field(rc, err)
        assert "truth: rig.coulomb_friction" in err and not out.exists()


def test_a_truth_arm_is_not_held_to_the_firmware_observers_rules(tmp_path, hostile):
    """The observer is designed on the design's drive: a truth with a weaker motor (stall force
    below the design's Kalman process noise) is a valid arm to run, not a config error."""
    d = hostile.base()
    stall = 1e-6 * d["motor"]["supply_voltage"] / (d["motor"]["resistance"] * d["carriage"]["pinion_radius"])
    assert stall < d["loop"]["kalman_force_noise"] and stall < d["loop"]["kalman_modal_noise"]
    d["truth"] = {"motor.torque_constant": 1e-6}
    arm = config.truth_config(config.validate(d))
    assert arm.motor.torque_constant == 1e-6
    d["motor"]["torque_constant"] = 1e-6  # as the design it is refused: its observer is ill-conditioned
    hostile.refused(tmp_path, {k: v for k, v in d.items() if k != "truth"}, "check", "loop.kalman_force_noise")


def test_backlash_on_an_almost_massless_carriage_is_one_line_not_an_overflow(tmp_path, hostile):
    """Found by the property test: ceil(inf) in the backlash's sub-step rule (OverflowError)."""
    d = hostile.base()
    d["carriage"]["mass"] = 5e-324
    d["drive"] = {"compliance": 2e-6, "backlash": 1e-4}
    hostile.refused(tmp_path, d, "check", "drive.backlash")


def test_rig_offsets_beyond_the_sensor_ranges_are_refused(tmp_path, hostile):
    for key, value in (("force_offset", 2.1), ("moment_offset", -0.21), ("latency_steps", 65), ("jitter", 2.0)):
        hostile.refused(tmp_path, _rig(hostile, **{key: value}), "check", f"rig.{key}")


def _serial(hostile, **changes):
    d = hostile.base("bicchi_3dof.toml")
    for key, value in changes.items():
        sec, _, f = key.partition("__")
        d.setdefault(sec, {})[f] = value
    return d


def test_a_servo_faster_than_a_hundredth_of_the_period_is_refused(tmp_path, hostile):
    """exp(-T / tau) of the SIL's servo lag reaches 0.0 (a math domain error in its settle
    count) below T / 700; the rule stops at T / 100 = 1e-4 s for the 10 ms schedule."""
    for command in ("check", "tables", "sil", "correct"):
        hostile.refused(tmp_path, _serial(hostile, sil__servo_time_constant=9e-5), command, "sil.servo_time_constant")
    config.validate(_serial(hostile, sil__servo_time_constant=1e-4))
    hostile.refused(tmp_path, _serial(hostile, sil__servo_time_constant=1e300), "check", "sil.servo_time_constant")


@pytest.mark.parametrize("command", ["tables", "sil"])
def test_a_schedule_period_the_serial_firmware_refuses_is_refused_before_any_work(
    command, tmp_path, monkeypatch, hostile
):
    """The serial-arm firmware's boot check takes periods in [1e-5, 0.1] s: tables and sil refuse
    others before computing anything; correct --schedule (no firmware) takes them."""
    from flexarm import pipeline, statics

    def never(*a, **k):
        raise AssertionError("the work started before the period was checked")

    d = _serial(hostile, schedule__sample_period=0.2)
    cfg, out = hostile.write(tmp_path, d), tmp_path / "out"
    rc, stdout, _, _ = hostile.run_in_process(["correct", str(cfg), "--schedule", "--json"])
    assert rc == 0, stdout
    monkeypatch.setattr(statics, "dh_joint_corrections", never)
    monkeypatch.setattr(pipeline, "collect_joint", never)
    rc, _, err, _ = hostile.run_in_process(hostile.argv_for(command, cfg, out))
    hostile.assert_one_line_naming_a_field(rc, err)
    assert "schedule.sample_period" in err and "[1e-05, 0.1]" in err and not out.exists()


def test_a_tracking_bound_finer_than_float32_is_refused(tmp_path, hostile):
    hostile.refused(
        tmp_path, _serial(hostile, schedule__tracking_error_max_rad=1e-7), "tables", "schedule.tracking_error_max_rad"
    )
    hostile.refused(
        tmp_path, _serial(hostile, schedule__tracking_error_max_rad=4.0), "tables", "schedule.tracking_error_max_rad"
    )


# ---------------------------------------------------------------------------------------------
# Physically sane ranges, float32 tables, bounded work.


@pytest.mark.parametrize(
    "key, value, where, command",
    [
        ("motor__supply_voltage", 1e-300, "motor.supply_voltage", "tables"),
        ("task__stroke", 1e300, "task.stroke", "simulate"),
        ("task__force_amplitude", 1e308, "task.force_amplitude", "correct"),
        ("task__force_amplitude", 1e308, "task.force_amplitude", "invert"),
    ],
)
def test_values_the_tables_and_the_mathematics_cannot_carry(key, value, where, command, tmp_path, hostile):
    hostile.refused(
        tmp_path, hostile.changed("default.toml", **{key: value}), command, where, process=command == "tables"
    )


def test_supply_below_1000_command_steps_is_refused_at_the_dbc_resolution(tmp_path, hostile):
    step = protocol.resolution("COMMAND", "armature_voltage")
    for supply, ok in ((1000 * step, True), (np.nextafter(1000 * step, 0), False)):
        # the IDENT run's voltages within the supply (their own rule)
        d = hostile.changed("default.toml", motor__supply_voltage=float(supply), ident__amplitude=0.5)
        if ok:
            config.validate(d)
        else:
            with pytest.raises(config.ConfigError, match=r"motor.supply_voltage"):
                config.validate(d)


def test_stroke_and_tip_loads_follow_the_dbc_sensor_ranges(hostile):
    enc = protocol.signal_range("SENSORS", "encoder_counts")[1]
    d = hostile.base()
    travel = enc * 2 * np.pi * d["carriage"]["pinion_radius"] / d["sensors"]["encoder_cpr"]
    d["loop"]["position_max"] = 10.0
    d["loop"]["velocity_max"] = 100.0
    config.validate(
        hostile.changed("default.toml", task__stroke=0.99 * travel, loop__position_max=10.0, loop__velocity_max=100.0)
    )
    with pytest.raises(config.ConfigError, match=r"task.stroke"):
        config.validate(
            hostile.changed(
                "default.toml", task__stroke=1.01 * travel, loop__position_max=10.0, loop__velocity_max=100.0
            )
        )
    f_max = protocol.signal_range("SENSORS", "tip_force")[1]
    with pytest.raises(config.ConfigError, match=r"task.force_amplitude: must be within the wrist"):
        config.validate(hostile.changed("default.toml", task__force_amplitude=1.01 * f_max))
    # with the payload's inertia over a 0.4 s move: the rule of the task as configured (a stiffer
    # beam keeps the static deflection small)
    d = hostile.changed(
        "default.toml", task__force_amplitude=0.97 * f_max, task__move_duration=0.4, beam__thickness=0.004
    )
    cfg = config.validate(d)
    with pytest.raises(config.ConfigError, match=r"task.force_amplitude: \|F\| plus the payload"):
        config.task_rules(cfg.to_dict())
    m_max = protocol.signal_range("SENSORS", "tip_moment")[1]
    with pytest.raises(config.ConfigError, match=r"task.moment_amplitude"):
        config.validate(hostile.changed("default.toml", task__moment_amplitude=-1.01 * m_max))


@pytest.mark.parametrize(
    "key, value, where",
    [
        ("task__end_time", 1e5, "inverse.sample_period"),  # 1e8 samples at 1 ms
        ("inverse__sample_period", 1e-5, "inverse.sample_period"),  # 3e5 samples x 1400 Hosono terms (contour hosono)
        ("loop__sample_period", 1e-6, "loop.sample_period"),  # below the range
        ("task__end_time", 1e6, "task.end_time"),  # beyond the range
    ],
)
def test_grids_are_bounded_before_anything_is_allocated(key, value, where, hostile):
    d = hostile.changed("default.toml", inverse__contour="hosono", **{key: value})
    tracemalloc.start()
    try:
        with pytest.raises(config.ConfigError) as info:
            config.validate(d)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert info.value.where == where
    assert peak < 64 * 2**20  # the refusal itself allocates at most one grid's worth
    assert "sample" in info.value.problem or "must be in" in info.value.problem


def test_the_host_grid_bound_is_inside_the_firmware_bounds():
    # codegen mirrors tablecheck.h (test_command_range compares them)
    assert config.MAX_SAMPLES <= codegen.RUN_STEPS_MAX
    assert config.firmware_constant("FA_RUN_STEPS_MAX", "tablecheck.h") == codegen.RUN_STEPS_MAX
    lo, hi, _, _ = config.RACK_ARM.sections[7].fields_by_name["sample_period"].check.bounds()
    assert (lo, hi) == (codegen.PERIOD_MIN_S, codegen.PERIOD_MAX_S)


def test_tables_refuses_a_y_ref_beyond_the_firmware_table_size_before_the_work(tmp_path, hostile):
    # 400001 samples at 10 us: a valid config (the line contour's work is bounded, not exceeded)
    d = hostile.changed(
        "default.toml",
        task__end_time=4.0,
        task__move_start=0.05,
        task__move_duration=3.9,
        inverse__sample_period=1e-5,
        loop__sample_period=1e-5,
        inverse__contour="line",
        inverse__bandwidth=0.6,
    )
    del d["sil"]
    cfg = hostile.write(tmp_path, d)
    rc, _, err, _ = hostile.run_in_process(["check", str(cfg)])
    assert rc == 0, err
    rc, _, err, _ = hostile.run_in_process(["tables", str(cfg), "--out", str(tmp_path / "out")], prepare_only=True)
    hostile.assert_one_line_naming_a_field(rc, err)
    assert "loop.sample_period" in err and "bytes" in err


def _table(data, name="u_ff", units=("V",)):
    return codegen.Table(name, np.asarray(data, dtype=float), units, 1e-3, 0.0, "test", "doc")


def test_float32_overflow_is_refused_naming_the_column():
    with pytest.raises(codegen.CodegenError, match=r"y_ref: y_ref column 1 \(m/s\).*beyond the float32 range"):
        codegen.encode(_table([[0.0, 1.0, 0.0], [0.0, 3.5e38, 0.0]], "y_ref", ("m", "m/s", "m/s^2")))


def test_float32_underflow_is_refused_unless_negligible_beside_the_column():
    # a column living below the normal range: its values would lose their precision or vanish
    with pytest.raises(codegen.CodegenError, match="below the normal float32 range"):
        codegen.encode(_table([[1e-39], [3e-39], [0.0]]))
    # a decaying tail through the subnormals beside values of order 1: stored as it is
    enc = codegen.encode(_table([[1e-45], [1e-40], [1.2]]))
    assert enc.raw[2] == np.float32(1.2) and abs(float(enc.raw[1]) - 1e-40) < 1.5e-45
    # the MODEL table: each fa_model_t field stands alone (a supply of 1e-40 V is no supply)
    from flexarm import inversion

    cfg = config.load(CONFIGS / "default.toml")
    model = inversion.firmware_model(cfg)
    model["supply_V"] = 1e-40
    flat = codegen.pack_model(model)[:, None]
    with pytest.raises(codegen.CodegenError, match=r"model\.supply_V"):
        codegen.encode(codegen.Table("model", flat, ("SI",), 0.0, 0.0, "test", "doc"))
    model["supply_V"] = 1e39
    with pytest.raises(codegen.CodegenError, match=r"model\.supply_V.*beyond"):
        codegen.encode(codegen.Table("model", codegen.pack_model(model)[:, None], ("SI",), 0.0, 0.0, "t", "d"))


def test_q15_full_scale_must_be_a_normal_float32():
    with pytest.raises(codegen.CodegenError, match="full scale"):
        codegen.encode(_table([[1e-39], [0.0]]), "q15")
    with pytest.raises(codegen.CodegenError, match="full scale"):
        codegen.encode(_table([[3.4028e38], [0.0]]), "q15")


def test_sigterm_removes_the_staging_folder_like_ctrl_c(tmp_path):
    """simulate computes inside its staging folder: kill it there, mid-run."""
    out = tmp_path / "sim"
    proc = subprocess.Popen(
        [*FLEXARM, "simulate", str(CONFIGS / "default.toml"), "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".sim.staging-*")):
        assert proc.poll() is None and time.monotonic() < deadline, "no staging folder appeared"
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "flexarm: terminated" and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no staging folder, no half-written target


def _interruptible():
    """The child's SIGINT as a terminal gives it: a shell without job control starts background
    commands (a CI job, `make test &`) with SIGINT ignored, which Python and so flexarm inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_does_the_same(tmp_path):
    out = tmp_path / "sim"
    proc = subprocess.Popen(
        [*FLEXARM, "simulate", str(CONFIGS / "default.toml"), "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_interruptible,
    )
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".sim.staging-*")):
        assert proc.poll() is None and time.monotonic() < deadline, "no staging folder appeared"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_an_internal_error_is_one_line_and_the_traceback_on_request(tmp_path, monkeypatch, hostile):
    from flexarm.commands import check

    def boom(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(check, "prepare", boom)
    rc, _, err, _ = hostile.run_in_process(["check", str(CONFIGS / "default.toml")])
    assert rc == 1 and err.strip().splitlines() == [
        "flexarm: internal error: ZeroDivisionError: a bug (please report it; FLEXARM_TRACEBACK=1 shows where)"
    ]
    monkeypatch.setenv("FLEXARM_TRACEBACK", "1")
    rc, _, err, _ = hostile.run_in_process(["check", str(CONFIGS / "default.toml")])
    assert rc == 1 and "Traceback" in err


# ---------------------------------------------------------------------------------------------
# Acceptance checks no config can switch off: the [sil] bounds.


@pytest.mark.parametrize(
    "key, value",
    [
        ("tip_rms_bound", 1e9),
        ("fault_zero_steps", 2**62),
        ("unstable_lambda", 0.0),
        ("drop_fraction", 1.0),
        ("garbage_per_step", 1e9),
        ("drop_error_factor", 1e9),
        ("realtime_miss_fraction", 1.0),
        ("command_timeout", 1e9),
    ],
)
def test_sil_bounds_that_switch_a_check_off_are_refused_by_check_and_every_command(key, value, tmp_path, hostile):
    data = hostile.changed("default.toml", **{f"sil__{key}": value})
    hostile.refused(tmp_path, data, "check", f"sil.{key}", process=key == "tip_rms_bound")
    for command in hostile.COMMANDS:
        if command != "check":
            cfg, out = hostile.write(tmp_path, data), tmp_path / "out"
            rc, _, err, _ = hostile.run_in_process(hostile.argv_for(command, cfg, out), prepare_only=True)
            hostile.assert_one_line_naming_a_field(rc, err)
            assert f"sil.{key}:" in err


def test_fault_zero_steps_bound_is_half_the_harness_after_fault_steps(hostile):
    from flexarm.sil.harness import AFTER_FAULT_STEPS

    config.validate(hostile.changed("default.toml", sil__fault_zero_steps=AFTER_FAULT_STEPS // 2))
    with pytest.raises(config.ConfigError, match=r"sil.fault_zero_steps"):
        config.validate(hostile.changed("default.toml", sil__fault_zero_steps=AFTER_FAULT_STEPS // 2 + 1))


@pytest.mark.parametrize(
    "changes, where",
    [
        # a bound above half the error of a run that does not move (0.396 of the stroke here)
        ({"sil__tip_rms_bound": 0.45}, "sil.tip_rms_bound"),
        ({"sil__drop_error_factor": 25.0}, "sil.drop_error_factor"),
        # below lambda0 = 0.476 of the 2-mode model: no divergence to check
        ({"sil__unstable_lambda": 0.3}, "sil.unstable_lambda"),
        # 3 drops expected in 3000 steps; 5 drops in a row likely at 0.09
        ({"sil__drop_fraction": 0.001}, "sil.drop_fraction"),
        ({"sil__drop_fraction": 0.09}, "sil.drop_fraction"),
        ({"sil__garbage_per_step": 0.002}, "sil.garbage_per_step"),
        ({"sil__stop_time": 2.8}, "sil.stop_fault_time"),
        ({"sil__stop_fault_time": 0.005}, "sil.stop_fault_time"),
        ({"task__stroke": 0.0}, "task.stroke"),
    ],
)
def test_sil_bounds_of_the_task_are_refused_by_check_and_sil(changes, where, tmp_path, hostile):
    data = hostile.changed("default.toml", **changes)
    hostile.refused(tmp_path, data, "check", where)
    hostile.refused(tmp_path, data, "sil", where, extra=("--scenarios", "all"))
    cfg, out = hostile.write(tmp_path, data), tmp_path / "out"
    # the commands that do not run the scenarios take the config
    assert hostile.run_in_process(hostile.argv_for("tables", cfg, out), prepare_only=True)[0] == 0


def test_sil_applies_the_bounds_to_the_defaults_of_a_missing_section(tmp_path, hostile):
    """Without [sil], the defaults (stop at 1 s, fault within 0.5 s) must fit the task too."""
    data = hostile.changed("default.toml", task__move_start=0.2, task__end_time=1.55)
    del data["sil"]
    cfg, out = hostile.write(tmp_path, data), tmp_path / "out"
    assert hostile.run_in_process(hostile.argv_for("sil", cfg, out), prepare_only=True)[0] == 0
    data["task"]["end_time"] = 1.45
    hostile.refused(tmp_path, data, "sil", "sil.stop_fault_time")
    assert (
        hostile.run_in_process(hostile.argv_for("check", hostile.write(tmp_path, data), out))[0] == 0
    )  # no [sil] to check


def test_every_committed_config_passes_check(hostile):
    for p in sorted(CONFIGS.glob("*.toml")):
        rc, _, err, _ = hostile.run_in_process(["check", str(p)])
        assert rc == 0, (p, err)


def test_what_is_not_a_config_file_is_one_line(tmp_path, hostile):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100000 + "]" * 100000 + "\n")
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (config.MAX_CONFIG_BYTES + 1) + "\n")
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    for path, phrase in (
        (fifo, "not a regular file"),
        ("/dev/zero", "not a regular file"),
        (tmp_path, "not a regular file"),
        (deep, "nested too deeply"),
        (big, "larger than"),
        (binary, "not valid TOML"),
        (tmp_path / "none", "cannot read"),
    ):
        rc, _, err, _ = hostile.run_in_process(["check", str(path)])
        hostile.assert_one_line_naming_a_field(rc, err)
        assert phrase in err


def test_a_riccati_equation_without_solution_names_the_noise_fields(limit_variant):
    """The ranges leave few such configs; the one the deep run found, with the ranges off."""
    from flexarm.commands.tables import check_firmware_model

    cfg = limit_variant(loop__kalman_modal_noise=474264.2911536267)
    with pytest.raises(config.ConfigError) as info:
        check_firmware_model(cfg)
    assert info.value.where == "loop.kalman_force_noise" and "Riccati" in info.value.problem


def test_an_unbounded_diagnostic_is_null_not_infinity(tmp_path, hostile):
    """fft contour on a 10 us inverse grid (300001 samples): the Hosono pole-crossing bound of the
    summary overflows; the result is finite and the bound is written as null."""
    d = hostile.changed("default.toml", inverse__sample_period=1e-5)
    del d["sil"]
    cfg, out = hostile.write(tmp_path, d), tmp_path / "inv"
    rc, stdout, err, _ = hostile.run_in_process(["invert", str(cfg), "--out", str(out)])
    assert rc == 0, err
    hostile.check_outputs("invert", out, stdout)
    assert '"pole_crossing_bound_V": null' in (out / "summary.json").read_text()


def test_a_joint_vectors_round_off_below_float32_beside_its_other_joints_is_stored():
    """A prismatic joint at 0 m beside revolute joints at ~1 rad: its set-point column is the
    solve's round-off, ~1e-32 m with subnormal entries (found by test_full_runs_tables on a
    dh_arm: the table was refused). Judged against the vector's scale it is negligible; the same
    column in a time-series table is not."""
    rows = [[0.9, 5.9e-32, -1.2], [0.8, 1.1e-38, -1.1], [0.7, 0.0, -1.0]]
    for name in ("joint_setpoint", "joint_nominal"):
        enc = codegen.encode(_table(rows, name, ("rad", "m", "rad")))
        assert enc.raw[1] == np.float32(5.9e-32) and enc.raw[3 * 2 + 2] == np.float32(-1.0)
    with pytest.raises(codegen.CodegenError, match=r"joint_limits column 1 \(m\).*below the normal float32 range"):
        codegen.encode(_table(rows, "joint_limits", ("rad", "m", "rad")))


def test_an_inverse_beyond_float32_is_refused_naming_the_contour(tmp_path, hostile):
    """The Hosono contour at a 4 ms grid with the moment from t = 0: u_ff reaches ~1e43 V, beyond
    float32; `tables` refuses it in one line that names inverse.contour (it named no field before;
    found by test_full_runs_sil)."""
    data = hostile.changed(
        "default.toml",
        inverse__contour="hosono",
        inverse__sample_period=0.004,
        loop__sample_period=0.004,
        task__moment_onset=0.0,
    )
    cfg, out = hostile.write(tmp_path, data), tmp_path / "out"
    rc, _, err, _ = hostile.run_in_process(["tables", str(cfg), "--numeric-env", "native", "--out", str(out)])
    hostile.assert_one_line_naming_a_field(rc, err)
    assert "beyond the float32 range" in err and "inverse.contour = hosono" in err, err
    assert not out.exists()
