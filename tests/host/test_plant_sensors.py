"""flexarm.plant.Sensors: seeded repeatability, encoder quantisation, noise levels."""


import numpy as np
import pytest

from flexarm import plant





def _outputs(n=20000):
    rng = np.random.default_rng(12345)
    return {"base": rng.uniform(-0.2, 0.2, n), "root_strain": rng.normal(0, 1e-4, n),
            "wrist_force": rng.normal(0, 0.5, n), "wrist_moment": rng.normal(0, 0.02, n),
            "current": rng.normal(0, 1.0, n)}


def test_equal_seeds_repeat_and_different_seeds_differ(variant):
    out = _outputs(1000)
    a = plant.Sensors(variant()).read(out)
    b = plant.Sensors(variant()).read(out)
    c = plant.Sensors(variant(sensors__seed=2)).read(out)
    for k in ("root_strain", "wrist_force", "wrist_moment"):
        assert np.array_equal(a[k], b[k])
        assert not np.array_equal(a[k], c[k])
    assert np.array_equal(a["encoder_counts"], c["encoder_counts"])     # the encoder has no noise


def test_encoder_quantisation(variant):
    cfg = variant()
    sens = plant.Sensors(cfg)
    step = 2 * np.pi * cfg.carriage.pinion_radius / cfg.sensors.encoder_cpr
    out = _outputs()
    rd = sens.read(out)
    assert rd["encoder_counts"].dtype.kind == "i"
    assert np.allclose(rd["base"], rd["encoder_counts"] * step, rtol=0, atol=1e-15)
    err = rd["base"] - out["base"]
    assert np.abs(err).max() <= step / 2 * (1 + 1e-9)
    # uniform quantisation error: std = step / sqrt(12)
    assert np.std(err) == pytest.approx(step / np.sqrt(12), rel=0.03)
    # one revolution of the pinion is cpr counts
    one_turn = sens.read({**{k: v[:1] for k, v in out.items()}, "base": np.array([2 * np.pi * cfg.carriage.pinion_radius])})
    assert one_turn["encoder_counts"][0] == cfg.sensors.encoder_cpr


def test_noise_levels_match_the_config(variant):
    cfg = variant(sensors__strain_noise=2e-7, sensors__force_noise=0.02, sensors__moment_noise=3e-4)
    out = _outputs()
    rd = plant.Sensors(cfg).read(out)
    n = len(out["base"])
    for key, sigma in (("root_strain", 2e-7), ("wrist_force", 0.02), ("wrist_moment", 3e-4)):
        e = rd[key] - out[key]
        # std of a 20000-sample estimate: relative spread 1/sqrt(2n) = 0.5 %; allow 4 sigma
        assert np.std(e) == pytest.approx(sigma, rel=4 / np.sqrt(2 * n))
        assert abs(np.mean(e)) < 4 * sigma / np.sqrt(n)
    assert np.array_equal(rd["current"], out["current"])


def test_scalar_readings_from_the_stepper(variant):
    cfg = variant()
    p = plant.Plant.from_config(cfg, input="voltage")
    st = p.stepper(cfg.loop.sample_period)
    sens = plant.Sensors(cfg)
    for _ in range(50):
        rd = sens.read(st.step(3.0, 0.1, 0.0))
    assert isinstance(rd["encoder_counts"], int) and isinstance(rd["root_strain"], float)
    assert rd["encoder_counts"] > 0                      # 3 V pushes the carriage forward
    bm = plant.Plant.from_config(cfg, input="base_motion").stepper(1e-3)
    assert np.isnan(sens.read(bm.step(0.001))["current"])


def test_readings_of_a_whole_simulation(variant):
    cfg = variant()
    t = np.arange(500) * 1e-3
    r = plant.Plant.from_config(cfg, input="voltage").simulate(t, np.full_like(t, 2.0))
    rd = plant.Sensors(cfg).read(r)
    assert rd["encoder_counts"].shape == t.shape and np.all(np.diff(rd["encoder_counts"]) >= 0)
    assert np.array_equal(rd["current"], r.current)
