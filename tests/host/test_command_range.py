"""The host's half of the firmware's command-range and boot-check rules: every encoded signal saturated to its DBC range
(COMMAND +/- 40 V, +/- 1e9 V, NaN, inf never wrap), a supply above the COMMAND range refused by
config validation, and the table set checks that mirror the firmware's boot check (one period
and start, bounds that equal the C constants, the MODEL's period, the schema-2 CRC)."""

import copy
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from flexarm import cli, codegen, config, protocol
from flexarm.codegen import Table
from flexarm.sil.codec import Codec

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "host" / "configs" / "default.toml"
CORE = ROOT / "firmware" / "core"


@pytest.fixture(scope="module")
def codec():
    return Codec(strain_per_unit=1e-7)


def _command(codec, volts):
    msg = codec.frame("COMMAND", {"armature_voltage": volts, "command_seq": 7, "sensor_seq_used": 8,
                                  "command_step": 9})
    kind, sig = codec.decode(msg)
    assert kind == "COMMAND" and (sig["command_seq"], sig["sensor_seq_used"], sig["command_step"]) == (7, 8, 9)
    return sig["armature_voltage"]


# --- item 1: saturation before the cast ---------------------------------------------------------

def test_unsaturated_encoding_does_not_survive_out_of_range_values():
    """What the saturation prevents on this side: cantools refuses (strict) or cannot pack the
    raw value (not strict): an exception in the middle of a run instead of a frame."""
    msg = protocol.message("COMMAND")
    values = {"armature_voltage": 40.0, "command_seq": 0, "sensor_seq_used": 0, "command_step": 0}
    with pytest.raises(Exception):
        msg.encode(values)
    with pytest.raises(OverflowError):
        msg.encode(values, strict=False)


@pytest.mark.parametrize("volts, want", [
    (40.0, 32.767), (-40.0, -32.767), (1e9, 32.767), (-1e9, -32.767),
    (math.inf, 32.767), (-math.inf, -32.767), (math.nan, 0.0), (32.767, 32.767), (-12.345, -12.345),
])
def test_command_requests_saturate_with_their_sign(codec, volts, want):
    assert _command(codec, volts) == pytest.approx(want, abs=1e-12)


def test_command_range_constants_are_the_dbc_range():
    lo, hi = protocol.signal_range("COMMAND", "armature_voltage")
    assert (lo, hi) == (-config.COMMAND_VOLTS_MAX, config.COMMAND_VOLTS_MAX) == \
        (-codegen.COMMAND_VOLTS_MAX, codegen.COMMAND_VOLTS_MAX)
    c = (CORE / "protocol.h").read_text()
    assert float(re.search(r"#define FA_COMMAND_VOLTS_MAX ([0-9.]+)f", c).group(1)) == hi


def test_nonfinite_and_huge_sensor_readings_go_out_as_invalid_codes(codec):
    for bad in (math.nan, math.inf, -math.inf, 1e300):
        msg = codec.sensors({"encoder_counts": bad, "root_strain": bad, "tip_force": bad, "tip_moment": bad}, 3)
        _, sig = codec.decode(msg)
        for name in ("encoder_counts", "root_strain_raw", "tip_force", "tip_moment"):
            assert sig[name] == pytest.approx(protocol.invalid_value("SENSORS", name)), (bad, name)


def test_saturate_clips_every_numeric_signal_and_keeps_names(codec):
    msg = protocol.message("CONTROL")
    out = Codec.saturate(msg, {"request": "ARM", "control_mode": 9, "control_seq": -4})
    top = protocol.signal_range("CONTROL", "control_mode")[1]  # the last mode, IDENT
    assert out == {"request": "ARM", "control_mode": top, "control_seq": 0} and top == 4
    assert codec.decode(codec.sync(2**32 + 5))[1]["sync_step"] == 5     # a step counter: modulo


# --- item 1: supply above the COMMAND range ------------------------------------------------------

def test_supply_above_the_command_range_is_refused_by_validation():
    data = tomllib.loads(DEFAULT.read_text())
    for ok in (24.0, config.COMMAND_VOLTS_MAX):
        d = copy.deepcopy(data)
        d["motor"]["supply_voltage"] = ok
        config.validate(d)
    for bad in (32.768, 48.0, 1e9):
        d = copy.deepcopy(data)
        d["motor"]["supply_voltage"] = bad
        with pytest.raises(config.ConfigError) as exc:
            config.validate(d)
        assert exc.value.where == "motor.supply_voltage" and "32.767" in exc.value.problem


def test_tables_with_a_48_volt_supply_exit_2_writing_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(DEFAULT.read_text().replace("supply_voltage = 24.0", "supply_voltage = 48.0"))
    assert "supply_voltage = 48.0" in cfg.read_text()
    assert cli.main(["tables", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "motor.supply_voltage" in err[0]
    assert not (tmp_path / "out").exists()


def test_tables_on_two_periods_exit_2_before_computing(tmp_path, capsys):
    data = DEFAULT.read_text()
    cfg = tmp_path / "c.toml"
    text = data.replace("sample_period = 1e-3", "sample_period = 2e-3", 1)   # [inverse] first
    assert tomllib.loads(text)["inverse"]["sample_period"] == 2e-3
    assert tomllib.loads(text)["loop"]["sample_period"] == 1e-3
    cfg.write_text(text)
    assert cli.main(["tables", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "differs from loop.sample_period" in err[0]
    assert not (tmp_path / "out").exists()


# --- item 2: the set check mirrors tablecheck.h ---------------------------------------------------

def _c_define(name, text):
    """Value of a numeric #define such as 1e-5f or (1u << 24)."""
    expr = re.search(rf"#define {name} \(?([^)/\n]+)\)?", text).group(1).strip()
    return eval(re.sub(r"(?<=\d)[uf]\b", "", expr), {})


def test_bounds_equal_the_firmware_constants():
    h = (CORE / "tablecheck.h").read_text()
    assert np.float32(_c_define("FA_PERIOD_MIN_S", h)) == np.float32(codegen.PERIOD_MIN_S)
    assert np.float32(_c_define("FA_PERIOD_MAX_S", h)) == np.float32(codegen.PERIOD_MAX_S)
    assert _c_define("FA_RUN_STEPS_MAX", h) == codegen.RUN_STEPS_MAX
    assert _c_define("FA_TABLE_MAX_BYTES", h) == codegen.TABLE_MAX_BYTES
    assert re.search(r"#define FA_TABLE_SCHEMA (\d+)u", (CORE / "fa_tables.h").read_text()).group(1) \
        == str(codegen.SCHEMA) == "2"


def _set(period=1e-3, t0=0.0, model_period=None, supply=24.0, rows=20, u_ff_period=None, ident_periods=2.0,
         ramp_rate=1.0, excitation=1.0):
    t = t0 + period * np.arange(rows)
    rng = np.random.default_rng(3)
    model = {name: rng.standard_normal(shape) if shape else 1.0 for name, shape in codegen.MODEL_FIELDS}
    model.update(n=2.0, supply_V=supply, period_s=period if model_period is None else model_period)
    model.update(ident_periods=ident_periods, ident_ramp_peak_V=0.5, ident_ramp_rate_V_per_s=ramp_rate, ident_pause_s=0.1)
    tables = [
        Table("u_ff", np.sin(t)[:, None], ("V",), u_ff_period or period, t0, "t", "u"),
        Table("w_b_ref", np.cos(t)[:, None], ("m",), period, t0, "t", "w"),
        Table("y_ref", np.c_[t, t, t], ("m", "m/s", "m/s^2"), period, t0, "t", "y"),
        Table("correction", 0 * t[:, None], ("m",), period, t0, "t", "c"),
        Table("model", codegen.pack_model(model)[:, None], ("SI",), period, t0, "t", "m"),
        Table("ident", excitation * np.sin(50 * t)[:, None], ("V",), period, t0, "t", "e"),
    ]
    return [codegen.encode(x) for x in tables]


def test_check_set_passes_a_consistent_set():
    codegen.check_set(_set())
    codegen.check_set(_set(period=codegen.PERIOD_MAX_S, t0=0.5))


@pytest.mark.parametrize("kw, phrase", [
    (dict(u_ff_period=2e-3), "u_ff: period"),
    (dict(model_period=2e-3), "model: discretised at"),
    (dict(supply=48.0), "above the COMMAND range"),
    (dict(period=1e-30), "outside the firmware's"),
    (dict(period=0.2), "outside the firmware's"),
    (dict(t0=-1e-3), "exceed the firmware's"),
    (dict(t0=1e30), "exceed the firmware's"),
    # the IDENT schedule: periods * rows + 4 Q beyond 2^24 steps, a ramp too slow, an
    # excitation beyond the supply (each also refused by tablecheck.c, FA_TR_IDENT)
    (dict(ident_periods=2.0**24 / 20 + 1), "IDENT schedule exceeds"),
    (dict(ramp_rate=1e-5), "IDENT schedule exceeds"),
    (dict(excitation=24.01 / np.sin(50 * 19e-3)), "excitation beyond the supply"),
])
def test_check_set_refuses_what_the_boot_check_refuses(kw, phrase):
    with pytest.raises(codegen.CodegenError, match=phrase):
        codegen.check_set(_set(**kw))


def test_check_set_refuses_a_start_that_differs_and_a_missing_table():
    encs = _set()
    moved = codegen.encode(Table("w_b_ref", encs[1].table.data, ("m",), 1e-3, 1e-3, "t", "w"))
    with pytest.raises(codegen.CodegenError, match="w_b_ref: start t0"):
        codegen.check_set([encs[0], moved, *encs[2:]])
    with pytest.raises(codegen.CodegenError, match="missing"):
        codegen.check_set(encs[:4])
    with pytest.raises(codegen.CodegenError, match=r"missing \['ident'\]"):
        codegen.check_set(encs[:5])


def test_committed_model_table_carries_the_loop_period():
    """tables/ was generated with the MODEL's period_s and every header on the loop period."""
    from flexarm.sil import tables as tbl
    man = tbl.manifest(ROOT / "tables")
    assert man["schema"] == 2
    assert {t["period_s"] for t in man["tables"]} == {float(np.float32(1e-3))}
    assert tbl.read_model(ROOT / "tables")["period_s"] == float(np.float32(1e-3))


def test_watchdog_fault_code_is_in_the_dbc_and_the_harness():
    from flexarm.sil import harness
    faults = protocol.choices("STATUS", "fault")
    assert faults[8] == "WATCHDOG" == harness.FAULT_NAMES[8]
    assert {k: v for k, v in faults.items() if k} == {k: v for k, v in harness.FAULT_NAMES.items() if k}
    sup = (CORE / "supervisor.h").read_text()
    assert re.search(r"FA_FAULT_WATCHDOG = 8\b", sup)


def test_harness_watchdog_bound_is_the_linux_ports():
    from flexarm.sil import harness
    text = (ROOT / "firmware" / "port" / "linux" / "main.c").read_text()
    us = int(re.search(r"#define WATCHDOG_LOCKSTEP_US (\d+)u", text).group(1))
    assert us == round(harness.SYNC_WATCHDOG_S * 1e6)
