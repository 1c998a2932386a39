"""The SIL's frames come from the DBC: round trips, the invalid code, garbage that never decodes,
the C tables read back exactly, a config written back as TOML."""

import tomllib

import numpy as np
import pytest

from flexarm import codegen, config
from flexarm.sil import runner
from flexarm.sil import tables as tbl
from flexarm.sil.codec import Codec
from flexarm.sil.plant_node import FirmwareStatus

DEFAULT = runner.ROOT / "host" / "configs" / "default.toml"


@pytest.fixture(scope="module")
def codec():
    return Codec(strain_per_unit=1e-7)


def test_sensor_frame_round_trip_at_dbc_resolution(codec):
    reading = {"encoder_counts": -12345, "root_strain": 3.21e-5, "tip_force": 0.1234, "tip_moment": -0.00321}
    msg = codec.sensors(reading, seq=300)
    assert msg.dlc == codec.m_sensors.length and not msg.is_extended_id
    kind, sig = codec.decode(msg)
    assert kind == "SENSORS"
    assert sig["encoder_counts"] == -12345
    assert sig["root_strain_raw"] == 321                     # 3.21e-5 / 1e-7 counts
    assert sig["tip_force"] == pytest.approx(0.123, abs=1e-12)
    assert sig["tip_moment"] == pytest.approx(-0.0032, abs=1e-12)
    assert sig["sensor_seq"] == 300 % 256


def test_over_range_reading_is_sent_as_the_invalid_code(codec):
    """An encoder beyond +/-2 m must not wrap or clip silently: the DBC's invalid code goes out."""
    for value in (1e9, -1e9):
        _, sig = codec.decode(codec.sensors({"encoder_counts": value, "root_strain": 0.0,
                                             "tip_force": 0.0, "tip_moment": 0.0}, 1))
        spec = next(s for s in codec.m_sensors.signals if s.name == "encoder_counts")
        assert sig["encoder_counts"] == -(2 ** (spec.length - 1))
    _, sig = codec.decode(codec.sensors({"encoder_counts": 0, "root_strain": 1.0, "tip_force": 5.0,
                                         "tip_moment": 0.0}, 1))
    assert sig["root_strain_raw"] == -(2 ** 13) and sig["tip_force"] == pytest.approx(-2.048)


def test_garbage_never_decodes_and_covers_both_kinds(codec):
    rng = np.random.default_rng(5)
    frames = [codec.garbage(rng) for _ in range(400)]
    assert all(codec.decode(f) == (None, None) for f in frames)
    known = {m.frame_id: m.length for m in codec.db.messages}
    wrong_dlc = [f for f in frames if f.arbitration_id in known]
    unknown = [f for f in frames if f.arbitration_id not in known]
    assert len(wrong_dlc) > 100 and len(unknown) > 100
    assert all(f.dlc != known[f.arbitration_id] for f in wrong_dlc)


def test_status_counters_unwrap_modulo_64():
    st = FirmwareStatus()
    base = {"deadline_misses": 0, "rejected_dlc": 60, "rejected_id": 0, "rejected_stale": 0, "rejected_state": 0,
            "send_failures": 0}
    st.update(base)
    st.update({**base, "rejected_dlc": 2})          # 60 -> 2: six more, wrapped
    st.update({**base, "rejected_dlc": 5})
    assert st.totals["rejected_dlc"] - st.first["rejected_dlc"] == 9
    st.update({**base, "rejected_dlc": 5, "send_failures": 15})
    st.update({**base, "rejected_dlc": 5, "send_failures": 1})     # 15 -> 1: two more, modulo 16
    assert st.totals["send_failures"] == 17


def test_status_counter_moduli_are_the_dbc_field_widths():
    from flexarm import protocol
    for name, mod in Codec.STATUS_COUNTERS.items():
        assert mod == 2 ** protocol.signal("STATUS", name).length, name


def test_c_tables_read_back_exactly(tmp_path):
    """Both storage formats and the MODEL struct come back as the values the firmware stores."""
    cfg = config.load(DEFAULT)
    t = np.arange(50) * 1e-3
    series = codegen.Table("y_ref", np.column_stack([np.sin(7 * t), np.cos(3 * t) / 3, t**2]),
                           ("m", "m/s", "m/s^2"), 1e-3, 0.0, "test", "test series")
    rng = np.random.default_rng(1)
    model = {name: rng.standard_normal(shape) if shape else float(rng.standard_normal())
             for name, shape in codegen.MODEL_FIELDS}
    model["n"] = 3.0
    mtab = codegen.Table("model", codegen.pack_model(model)[:, None], ("SI",), 0.0, 0.0, "test", "model")
    others = [codegen.Table(name, np.sin((i + 2) * t)[:, None], (unit,), 1e-3, 0.0, "test", name)
              for i, (name, unit) in enumerate((("u_ff", "V"), ("w_b_ref", "m"), ("correction", "m")))]
    ident = codegen.Table("ident", np.sin(5 * t)[:, None], ("V",), 1e-3, 0.0, "test", "ident")
    for fmt in ("f32", "q15"):
        encs = [codegen.encode(x, fmt) for x in (*others, series)] + [codegen.encode(mtab, "f32")]
        encs.append(codegen.encode(ident, fmt))  # always Q15 (codegen.encode)
        assert encs[-1].format == codegen.FORMAT_Q15
        files = codegen.render(encs, cfg.hash, "test.toml")
        d = tmp_path / fmt
        d.mkdir()
        for name, text in files.items():
            (d / name).write_text(text)
        got = tbl.read_table(d, "y_ref")
        if fmt == "f32":
            np.testing.assert_array_equal(got, series.data.astype(np.float32).astype(float))
        else:
            enc = encs[3]
            np.testing.assert_array_equal(got.ravel() * codegen.Q15_ONE / float(enc.scale), enc.raw)
            assert 0 < np.max(np.abs(got - series.data)) < 1e-4 * np.max(np.abs(series.data))
        back = tbl.read_model(d)
        for name, _ in codegen.MODEL_FIELDS:
            np.testing.assert_array_equal(back[name], np.float32(model[name]).astype(float))


def test_derived_config_round_trips_through_toml():
    cfg = config.load(DEFAULT)
    same = config.validate(tomllib.loads(runner.dump_toml(cfg.to_dict())))
    assert same.hash == cfg.hash
    other = config.validate(tomllib.loads(runner.dump_toml(runner.config_for_lambda(cfg, 0.9))))
    assert other.loop["lambda"] == 0.9 and other.loop.allow_unstable is True
    assert other.hash != cfg.hash
