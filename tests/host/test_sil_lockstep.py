"""The fast lockstep path (flexarm.sil.lockstep): the compiled firmware core in this process.

The firmware's behaviour through the library is checked against what the contract says it does,
computed here from the tables: the feed-forward read at mid-step (its rounding carried), the
IDENT excitation of the host's schedule plus the hold on the logged encoder. The logs it writes
are the SIL's formats: the candump log and signals.csv give the same samples.
"""

import math

import numpy as np
import pytest

from flexarm import codegen, protocol
from flexarm.ident import excitation, log
from flexarm.sil import lockstep

LSB = protocol.resolution("COMMAND", "armature_voltage")


def test_a_library_that_is_not_built_is_named(tmp_path):
    with pytest.raises(lockstep.LockstepUnavailable, match="make -C firmware lib"):
        lockstep.load_library(tmp_path / "libnone.so")


def test_the_core_refuses_a_damaged_table(lockstep_lib, default_cfg, default_tables):
    import dataclasses

    encs = list(default_tables)
    encs[0] = dataclasses.replace(encs[0], crc32=encs[0].crc32 ^ 1)
    core = lockstep.Core(encs)
    assert core.reason == "crc"
    with pytest.raises(ValueError, match="refused the tables: crc"):
        lockstep.run(encs, default_cfg, "ff", 10, core=core)
    assert lockstep.Core(default_tables).reason == "none"


def test_ff_commands_are_the_feed_forward_at_mid_step(lockstep_lib, default_cfg, default_tables):
    """Each COMMAND within one code of u_ff((k + 1/2) T), their running sum within half a code of
    the feed-forward's (the rounding error carried, controller.c), over the move."""
    run = lockstep.run(default_tables, default_cfg, "ff", 1600)
    u = next(e for e in default_tables if e.table.name == "u_ff").raw.astype(float)
    k = np.arange(run.steps)
    want = 0.5 * (u[k] + u[k + 1])  # the streamer's interpolation at mid-step (float32 inputs)
    got = run.signals["volts"]
    eps = 4 * np.finfo(np.float32).eps * np.max(np.abs(u))  # float32 arithmetic of the core
    assert np.max(np.abs(got - want)) <= LSB + eps
    assert np.max(np.abs(np.cumsum(got - want))) <= 0.5 * LSB + run.steps * eps
    assert np.max(np.abs(want)) > 1.0  # the move, not a trivial zero
    assert run.fault is None and run.final_state == "RUNNING"


def test_ident_commands_are_the_excitation_plus_the_hold(lockstep_lib, default_cfg, default_tables, ident_run_design):
    """volts = e[k] - Kp (x_b - x_start) - Kd x_b' (fa_tables.h) with e from the host's schedule
    (multisine table as stored, pause, ramp) and x_b the logged encoder: the host's schedule and
    the firmware's agree step by step, to the COMMAND's rounding."""
    run, folder = ident_run_design
    s = log.read(folder / "frames.log", default_cfg)
    sched = excitation.schedule(default_cfg)
    table = next(e for e in default_tables if e.table.name == "ident")
    assert table.format == codegen.FORMAT_Q15
    period = (np.float32(table.scale) * table.raw.astype(np.float32) / np.float32(32768)).astype(float)
    e = np.zeros(sched.end_step + 20)
    e[: sched.excite_steps] = np.tile(period, sched.periods)
    r0, r1 = sched.ramp_steps()
    e[r0:r1] = excitation.ramp(sched)
    fields = excitation.model_fields(default_cfg)
    kp = float(np.float32(fields["ident_kp"]))
    assert fields["ident_kd"] == 0.0  # the default arm's back-EMF damps the carriage (excitation doc)
    x_start = 0.0  # the plant is at rest at ARM, the encoder reads 0
    n = len(s)
    want = e[:n] - kp * (s.encoder_m - x_start)
    assert n == sched.end_step + 20 and run.fault is None
    eps = 4 * np.finfo(np.float32).eps * (np.max(np.abs(period)) + 1.0)
    assert np.max(np.abs(s.volts - want)) <= 0.5 * LSB + eps
    # the ramp moved the carriage against the hold (up to about peak / Kp = 8 cm, less the
    # time constant of the creep); the pause was the hold alone; the run ended done
    assert np.max(np.abs(s.encoder_m[r0:r1])) > 0.25 * excitation.settings(default_cfg)["ramp_peak"] / kp
    pause = slice(sched.excite_steps, r0)
    assert np.max(np.abs(s.volts[pause] + kp * s.encoder_m[pause])) <= 0.5 * LSB + eps
    assert run.final_state == "DONE"


def test_candump_log_and_signals_give_the_same_samples(default_cfg, ident_run_design):
    _, folder = ident_run_design
    a = log.read(folder / "frames.log", default_cfg)
    b = log.read(folder / "signals.csv", default_cfg)
    assert len(a) == len(b) and a.source == "candump" and b.source == "signals.csv"
    # signals.csv holds 9 significant digits (report.Signals.to_csv); the counts are integers
    assert np.max(np.abs(a.volts - b.volts)) <= 5e-9 * np.max(np.abs(a.volts))
    assert np.array_equal(a.encoder_m, b.encoder_m)
    # the candump carries the strain as its raw count (1e-7), signals.csv the reading itself
    assert np.max(np.abs(a.strain - b.strain)) <= 0.5 * default_cfg.loop.strain_per_count * (1 + 1e-9)
    assert a.config_hash16 == int.from_bytes(bytes.fromhex(default_cfg.hash[:4]), "little")


def test_the_log_is_candump_with_every_frame_in_bus_order(ident_run_design):
    run, folder = ident_run_design
    lines = (folder / "frames.log").read_text().splitlines()
    assert len(lines) == len(run.frames)
    ids = [int(line.split()[2].split("#")[0], 16) for line in lines]
    per_step = {protocol.frame_id(n): ids.count(protocol.frame_id(n)) for n in ("SENSORS", "SYNC", "COMMAND", "STATUS")}
    assert per_step[protocol.frame_id("SENSORS")] == per_step[protocol.frame_id("SYNC")]
    assert per_step[protocol.frame_id("COMMAND")] == per_step[protocol.frame_id("STATUS")]
    times = [float(line.split()[0].strip("()")) for line in lines]
    assert all(b >= a for a, b in zip(times, times[1:]))
    assert math.isclose(times[-1], (per_step[protocol.frame_id("SYNC")] - 1) * 1e-3, rel_tol=1e-9)
