"""The SIL plant (sil.arm.SilArm) is flexarm.plant's stepper and sensors, only faster: checked
step by step against plant.Stepper and plant.Sensors, saturation and environment loads included."""


import numpy as np
import pytest

from flexarm import beam, config
from flexarm import plant as fe
from flexarm.sil.arm import SilArm, desired_tip
from flexarm import paths

DEFAULT = paths.ROOT / "host" / "configs" / "default.toml"


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


@pytest.mark.parametrize("inductance", [0.0, 2e-3])
def test_steps_and_readings_equal_the_plant_modules(cfg, inductance):
    d = cfg.to_dict()
    d["motor"]["inductance"] = inductance                 # armature current as a state, or algebraic
    cfg = config.validate(d)
    arm = SilArm(cfg, lam=0.4)
    ref = fe.Plant.from_config(cfg, fraction=0.4).stepper(cfg.loop.sample_period)
    sens = fe.Sensors(cfg)
    rng = np.random.default_rng(7)
    volts = np.r_[rng.normal(0, 3, 300), np.full(20, 40.0), np.full(20, -40.0)]   # beyond the supply too
    T, task = cfg.loop.sample_period, cfg.task
    for k, u in enumerate(volts):
        mine = arm.sensors()
        out = ref.outputs() if k == 0 else out
        theirs = sens.read(out)
        assert mine["encoder_counts"] == theirs["encoder_counts"]
        for a, b in (("root_strain", "root_strain"), ("tip_force", "wrist_force"), ("tip_moment", "wrist_moment")):
            assert mine[a] == pytest.approx(theirs[b], rel=1e-9, abs=1e-15)
        t = k * T
        F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t)
        M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t)
        assert arm.loads() == (pytest.approx(F), pytest.approx(M))
        arm.step(u)
        out = ref.step(u, F, M)
        scale = max(1e-6, abs(out["tip"]))
        for name, got in (("tip", arm.tip()), ("base", arm.base()), ("point", arm.point(0.4)),
                          ("root_strain", arm.strain())):
            assert got == pytest.approx(out[name], rel=1e-9, abs=1e-12 * scale), (k, name)
    assert abs(arm.tip()) > 1e-3                         # the sequence really moved the arm


def test_reset_repeats_the_run_exactly(cfg):
    arm = SilArm(cfg)
    first = []
    for _ in range(2):
        arm.reset()
        seq = []
        for k in range(50):
            seq.append(arm.sensors()["root_strain"])
            arm.step(2.0)
        first.append((seq, arm.tip()))
    assert first[0] == first[1]


def test_desired_tip_is_the_task_move(cfg):
    t = np.array([0.0, cfg.task.move_start, cfg.task.move_start + cfg.task.move_duration / 2, cfg.task.end_time])
    np.testing.assert_allclose(desired_tip(cfg, t), [0, 0, cfg.task.stroke / 2, cfg.task.stroke], atol=1e-15)
