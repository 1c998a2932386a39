"""Truth separate from design: the [truth] table and --truth files, validated like every config,
and the config hash (what the tables carry) blind to them. The rig fields ([rig], [drive]) are
off by default, so the default config's hash is that of the committed tables."""

import copy
import json
import tomllib

import pytest

from flexarm import config, paths

DEFAULT = paths.ROOT / "host" / "configs" / "default.toml"


def default_data():
    return tomllib.loads(DEFAULT.read_text())


def with_truth(truth):
    d = default_data()
    d["truth"] = truth
    return d


def test_default_hash_is_the_committed_tables_hash():
    manifest = json.loads((paths.ROOT / "tables" / "manifest.json").read_text())
    assert config.load(DEFAULT).hash == manifest["config_hash"]


def test_truth_leaves_the_design_hash_and_fields_alone():
    design = config.load(DEFAULT)
    cfg = config.validate(with_truth({"payload.mass": 0.065, "rig.coulomb_friction": 0.2}))
    assert cfg.hash == design.hash
    assert cfg.payload.mass == design.payload.mass == 0.05
    assert "rig" not in cfg
    assert cfg.truth_table == {"payload.mass": 0.065, "rig.coulomb_friction": 0.2}
    arm = config.truth_config(cfg)
    assert arm.payload.mass == 0.065 and arm.rig.coulomb_friction == 0.2
    assert arm.rig.static_friction_ratio == 1.0  # the section's other fields at their defaults
    assert dict(arm.overrides) == cfg.truth_table
    assert arm.hash != design.hash  # the truth arm is another arm
    # every field but the overridden ones is the design's
    a, b = arm.to_dict(), design.to_dict()
    a["payload"]["mass"] = b["payload"]["mass"]
    del a["rig"]
    assert a == b


def test_no_truth_is_the_design_itself():
    design = config.load(DEFAULT)
    assert config.truth_config(design) is design
    assert dict(design.overrides) == {} and design.truth_table == {}


def test_nested_and_dotted_truth_keys_are_the_same():
    a = config.validate(with_truth({"payload.mass": 0.07, "beam.youngs_modulus": 6.5e10}))
    b = config.validate(with_truth({"payload": {"mass": 0.07}, "beam": {"youngs_modulus": 6.5e10}}))
    assert a.truth_table == b.truth_table


def test_extra_truth_overrides_the_configs_own():
    cfg = config.validate(with_truth({"payload.mass": 0.07, "motor.torque_constant": 0.046}))
    arm = config.truth_config(cfg, {"payload.mass": 0.065})
    assert arm.payload.mass == 0.065 and arm.motor.torque_constant == 0.046
    assert dict(arm.overrides) == {"motor.torque_constant": 0.046, "payload.mass": 0.065}


@pytest.mark.parametrize(
    "truth, where, phrase",
    [
        ({"payload.masss": 0.1}, "truth.payload.masss", "unknown field"),
        ({"payloads.mass": 0.1}, "truth.payloads.mass", "unknown section"),
        ({"task.stroke": 0.2}, "truth.task.stroke", "not a physical field"),
        ({"loop.lambda": 0.2}, "truth.loop.lambda", "not a physical field"),
        ({"plant.substeps": 8}, "truth.plant.substeps", "not a physical field"),
        ({"sil.mode": "ff"}, "truth.sil.mode", "not a physical field"),
        ({"payload": 0.1}, "truth.payload", "SECTION.FIELD"),
        ({"payload.mass": -0.1}, "truth.payload.mass", "must be in [0, "),
        ({"payload.mass": "heavy"}, "truth.payload.mass", "expected a number"),
        ({"rig.latency_steps": 1.5}, "truth.rig.latency_steps", "expected an integer"),
        ({"rig.static_friction_ratio": 0.5}, "truth.rig.static_friction_ratio", "must be in [1, 10]"),
        ({"motor.supply_voltage": 40.0}, "truth.motor.supply_voltage", "32.767"),  # above the COMMAND range
        # the arm the truth makes is checked by every rule of the kind
        ({"payload.mass": 500.0}, "truth: payload.mass", "times the beam's mass"),
        ({"drive.backlash": 1e-4}, "truth: drive.compliance", "missing field"),
        ({"drive.compliance": 0.0, "drive.backlash": 1e-4}, "truth: drive.backlash", "compliance > 0"),
        ({"rig.jitter": 0.002}, "truth: rig.jitter", "less than loop.sample_period"),
    ],
)
def test_bad_truth_names_its_field(truth, where, phrase):
    with pytest.raises(config.ConfigError) as info:
        config.validate(with_truth(truth))
    assert info.value.where == where
    assert phrase in info.value.problem


def test_truth_only_in_kinds_that_run_a_plant():
    d = tomllib.loads((paths.ROOT / "host" / "configs" / "bicchi_3dof.toml").read_text())
    d["truth"] = {"joint.a": 1.0}
    with pytest.raises(config.ConfigError) as info:
        config.validate(d)
    assert info.value.where == "truth" and "unknown section" in info.value.problem


def test_truth_file_holds_one_truth_table(tmp_path):
    good = tmp_path / "truth.toml"
    good.write_text('[truth]\n"payload.mass" = 0.065\nrig.latency_steps = 1\n')
    assert config.load_truth(good) == {"payload.mass": 0.065, "rig.latency_steps": 1}
    for text, phrase in [
        ('[beam]\nlength = 0.6\n[truth]\n"payload.mass" = 0.065\n', "found beam"),
        ('"payload.mass" = 0.065\n', "found payload"),
        ("", "no [truth] table"),
        ("[truth\n", "not valid TOML"),
    ]:
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(config.ConfigError) as info:
            config.load_truth(bad)
        assert phrase in str(info.value)
    bad.write_text('[truth]\n"task.stroke" = 0.2\n')
    with pytest.raises(config.ConfigError) as info:
        config.load_truth(bad)
    assert info.value.where == f"{bad}: truth.task.stroke"


def test_rig_fields_are_off_by_default_and_checked():
    d = default_data()
    d["rig"] = {}
    d["drive"] = {"compliance": 0.0}
    cfg = config.validate(d)
    assert cfg.rig.coulomb_friction == 0.0 and cfg.rig.latency_steps == 0 and cfg.rig.jitter == 0.0
    assert cfg.drive.backlash == 0.0 and cfg.drive.damping == 0.0 and cfg.rig.current_limited is False
    for mutate, where, phrase in [
        (lambda d: d["rig"].update(coulomb_friction=-0.1), "rig.coulomb_friction", "must be in"),
        (lambda d: d["rig"].update(latency_steps=65), "rig.latency_steps", "must be in [0, 64]"),
        (lambda d: d["rig"].update(encoder_scale_error=0.6), "rig.encoder_scale_error", "must be in"),
        (lambda d: d["drive"].update(backlash=1e-4), "drive.backlash", "compliance > 0"),
        (
            lambda d: (d["drive"].update(compliance=1e-5), d["motor"].update(rotor_inertia=0.0, shaft_inertia=0.0)),
            "drive.compliance",
            "motor's inertia",
        ),
        # a stiff drive's contact (2.2 kHz) must span sub-steps: 14 of them at 1 kHz
        (lambda d: d["drive"].update(compliance=1e-7, backlash=1e-4), "plant.substeps", "at least 14 sub-steps"),
    ]:
        e = copy.deepcopy(d)
        mutate(e)
        with pytest.raises(config.ConfigError) as info:
            config.validate(e)
        assert info.value.where == where and phrase in info.value.problem


def test_latency_bound_is_the_c_plants_buffer():
    """rig.latency_steps may not exceed what firmware/sil/plant_step.h buffers."""
    import re

    header = (paths.ROOT / "firmware" / "sil" / "plant_step.h").read_text()
    cap = int(re.search(r"#define SIL_LATENCY_MAX (\d+)u", header).group(1))
    d = default_data()
    d["rig"] = {"latency_steps": cap}
    assert config.validate(d).rig.latency_steps == cap
    d["rig"] = {"latency_steps": cap + 1}
    with pytest.raises(config.ConfigError, match="rig.latency_steps"):
        config.validate(d)
