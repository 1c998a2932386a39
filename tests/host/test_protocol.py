"""The DBC through flexarm.protocol: every message round-trips at its resolution, the frames
fit classic CAN, the value tables are what the firmware uses, and the ranges and resolutions
cover the default arm's physics (travel, strain, loads, supply) at or below its sensor noise."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexarm import config, protocol
from flexarm import paths

ROOT = paths.ROOT
CFG = config.load(ROOT / "host" / "configs" / "default.toml")
NAMES = [m.name for m in protocol.load_database().messages]


def test_messages_are_classic_can_with_unique_standard_ids():
    db = protocol.load_database()
    ids = [m.frame_id for m in db.messages]
    assert sorted(NAMES) == ["COMMAND", "CONTROL", "HEARTBEAT", "JOINT_SETPOINT", "JOINT_STATE", "SENSORS", "STATUS",
                             "SYNC", "WRENCH"]
    assert len(set(ids)) == len(ids)
    for m in db.messages:
        assert not m.is_extended_frame and 0 < m.length <= 8 and m.frame_id < 0x800
        assert sum(s.length for s in m.signals) <= 8 * m.length


def _value(sig, draw):
    """A physical value on the signal's raw grid within its DBC range."""
    lo = math.ceil((sig.minimum - sig.offset) / sig.scale - 1e-9)
    hi = math.floor((sig.maximum - sig.offset) / sig.scale + 1e-9)
    raw = draw(st.integers(lo, hi))
    return raw * sig.scale + sig.offset


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_round_trip_at_resolution(name, data):
    msg = protocol.message(name)
    values = {s.name: _value(s, data.draw) for s in msg.signals}
    payload = protocol.encode(name, values)
    assert len(payload) == msg.length
    back = protocol.decode(name, payload)
    by_id = protocol.decode(msg.frame_id, payload)
    for s in msg.signals:
        assert back[s.name] == pytest.approx(values[s.name], abs=s.scale / 2)
        assert by_id[s.name] == back[s.name]


def test_joint_frames_carry_float32_positions_and_eight_joints():
    """The serial arm's frames: positions as IEEE float32 (what the tables store, bit for bit),
    joint indices 0..7 (FA_JOINT_MAX), one wrench component of 12 per WRENCH frame."""
    import struct

    for name, sig in (("JOINT_SETPOINT", "sp_position"), ("JOINT_STATE", "js_position"), ("WRENCH", "wr_value")):
        s = protocol.signal(name, sig)
        assert s.is_float and s.length == 32
    for name, sig in (("JOINT_SETPOINT", "sp_joint"), ("JOINT_STATE", "js_joint")):
        assert protocol.signal_range(name, sig) == (0, 7)
    assert protocol.signal_range("WRENCH", "wr_index") == (0, 11)
    q = struct.unpack("<f", struct.pack("<f", -0.06582))[0]
    values = dict(sp_joint=4, sp_hold=1, sp_nominal=0, sp_seq=9, sp_position=q, sp_step=65535)
    assert protocol.decode("JOINT_SETPOINT", protocol.encode("JOINT_SETPOINT", values))["sp_position"] == q


def test_out_of_range_values_are_refused_and_lengths_checked():
    ok = dict(armature_voltage=1.0, command_seq=1, sensor_seq_used=1, command_step=1)
    protocol.encode("COMMAND", ok)
    with pytest.raises(Exception):
        protocol.encode("COMMAND", dict(ok, armature_voltage=40.0))
    with pytest.raises(ValueError):
        protocol.decode("COMMAND", bytes(7))


def test_invalid_marks_are_outside_the_ranges():
    for sig in ("encoder_counts", "root_strain_raw", "tip_force", "tip_moment"):
        lo, hi = protocol.signal_range("SENSORS", sig)
        bad = protocol.invalid_value("SENSORS", sig)
        assert bad < lo and lo == -hi
        assert bad == pytest.approx(lo - protocol.resolution("SENSORS", sig))
    with pytest.raises(ValueError):
        protocol.invalid_value("SENSORS", "sensor_seq")


def test_value_tables_match_the_firmware_codes():
    # the C side checks the same codes at compile time (core/protocol.c)
    assert protocol.choices("STATUS", "state") == {0: "BOOT", 1: "IDLE", 2: "ARMED", 3: "RUNNING",
                                                   4: "DONE", 5: "FAULT"}
    assert protocol.choices("CONTROL", "request")[4] == "CLEAR_FAULT"
    assert protocol.choices("CONTROL", "control_mode") == {0: "UNCHANGED", 1: "FEEDFORWARD",
                                                           2: "LOOP", 3: "BOTH", 4: "IDENT"}
    # STATUS reports every mode CONTROL can set, with the same codes, and nothing else
    assert protocol.choices("STATUS", "mode") == {k: v for k, v in protocol.choices("CONTROL", "control_mode").items()
                                                  if k}
    assert protocol.signal_range("STATUS", "mode") == (1, 4)
    faults = protocol.choices("STATUS", "fault")
    assert set(faults.values()) >= {"TABLE_CRC", "TABLE_SCHEMA", "SENSOR_TIMEOUT", "SENSOR_RANGE",
                                    "DIVERGENCE", "DEADLINE", "NONFINITE"}
    assert protocol.signal_range("STATUS", "fault")[1] >= max(faults)


def test_ranges_cover_the_default_arm():
    m_per_count = 2 * math.pi * CFG.carriage.pinion_radius / CFG.sensors.encoder_cpr
    travel = protocol.signal_range("SENSORS", "encoder_counts")[1] * m_per_count
    assert travel >= 2 * abs(CFG.task.stroke)
    # root strain of the static tip load: (F l + M) (h / 2) / EI
    b = CFG.beam
    ei = b.youngs_modulus * b.width * b.thickness ** 3 / 12
    strain = (abs(CFG.task.force_amplitude) * b.length + abs(CFG.task.moment_amplitude)) \
        * b.thickness / 2 / ei
    assert protocol.signal_range("SENSORS", "root_strain_raw")[1] * CFG.loop.strain_per_count >= 5 * strain
    assert protocol.signal_range("SENSORS", "tip_force")[1] >= 10 * abs(CFG.task.force_amplitude)
    assert protocol.signal_range("SENSORS", "tip_moment")[1] >= 10 * abs(CFG.task.moment_amplitude)
    assert protocol.signal_range("COMMAND", "armature_voltage")[1] >= CFG.motor.supply_voltage
    assert protocol.signal_range("HEARTBEAT", "hb_lambda")[1] >= 1.0


def test_resolutions_are_at_or_below_the_sensor_noise():
    s = CFG.sensors
    assert protocol.resolution("SENSORS", "tip_force") <= s.force_noise
    assert protocol.resolution("SENSORS", "tip_moment") <= s.moment_noise
    assert CFG.loop.strain_per_count <= s.strain_noise
    assert protocol.resolution("COMMAND", "armature_voltage") <= 1e-3 * 3.0  # 0.1 % of the 3 V move
