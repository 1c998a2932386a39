"""The firmware's model (fa_model_t), its references and the closed-loop pre-check."""

import re

import numpy as np
import pytest

from flexarm import config
from flexarm.inversion import exact, firmware as fw, rack
from flexarm.section import beam_section
from flexarm import paths

ROOT = paths.ROOT
DEFAULT = ROOT / "host" / "configs" / "default.toml"
HEADER = ROOT / "firmware" / "core" / "fa_tables.h"


def _cfg(variant, **loop):
    """Default config with [loop] fields changed."""
    return variant(**{f"loop__{k}": v for k, v in loop.items()})


@pytest.fixture(scope="module")
def cfg():
    return config.load(DEFAULT)


@pytest.fixture(scope="module")
def model(cfg):
    return fw.firmware_model(cfg)


@pytest.fixture(scope="module")
def refs(cfg):
    """References from our own FFT solution (fast); beam.inverse_dynamics is compared once below."""
    return fw.firmware_references(cfg, source="fft")


@pytest.fixture(scope="module")
def beam_refs(cfg):
    """References from beam.inverse_dynamics (with its feed-forward voltage), computed once."""
    return fw.firmware_references(cfg)


def header_fields():
    body = HEADER.read_text().split("typedef struct {")[-1].split("} fa_model_t;")[0]
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    names = []
    for decl in body.split(";"):
        decl = decl.strip()
        if decl.startswith("float"):
            for part in decl[len("float"):].split(","):
                names.append(part.strip().split("[")[0])
    return names


def test_keys_are_exactly_the_header_fields_with_true_shapes(cfg, model):
    assert sorted(model) == sorted(header_fields())
    n = cfg.loop.modes + 1
    shapes = {"A": (2 * n, 2 * n), "B": (2 * n,), "E": (2 * n, 2), "C": (2, 2 * n), "L": (2 * n, 2),
              "ay": (2 * n,), "ew": (2,), "cy": (n,), "state_max": (2 * n,)}
    for k, v in model.items():
        assert np.shape(v) == shapes.get(k, ()), k
        assert np.all(np.isfinite(v)), k
    assert model["n"] == n


def test_discrete_model_is_the_exact_zoh_of_the_continuous_one(cfg, model):
    """Integrate the continuous model finely under a held f and w and compare with A x + B f + E w."""
    arm = rack.rack_arm(cfg, payload=fw.FIRMWARE_PAYLOAD)
    Ac, Bc, Ec = arm.state_space()
    rng = np.random.default_rng(0)
    x0, f, w = rng.normal(size=Ac.shape[0]) * 1e-3, 0.7, np.array([0.1, 0.004])
    h = cfg.loop.sample_period / 2000
    x = x0.copy()
    for _ in range(2000):     # RK4
        g = lambda z: Ac @ z + Bc[:, 0] * f + Ec @ w
        k1 = g(x); k2 = g(x + h / 2 * k1); k3 = g(x + h / 2 * k2); k4 = g(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert model["A"] @ x0 + model["B"] * f + model["E"] @ w == pytest.approx(x, rel=1e-9, abs=1e-14)


def test_output_acceleration_row_matches_the_model(cfg, model):
    """y'' = ay.x + by f + ew.w is cy . q'' of the continuous model."""
    arm = rack.rack_arm(cfg, payload=fw.FIRMWARE_PAYLOAD)
    Ac, Bc, Ec = arm.state_space()
    n = arm.n
    rng = np.random.default_rng(1)
    x, f, w = rng.normal(size=2 * n), rng.normal(), rng.normal(size=2)
    qdd = (Ac @ x + Bc[:, 0] * f + Ec @ w)[n:]
    assert model["ay"] @ x + model["by"] * f + model["ew"] @ w == pytest.approx(model["cy"] @ qdd, rel=1e-10)
    assert model["cy"][0] == 1.0
    assert model["cy"][1:] == pytest.approx(arm.modes.phi(cfg.loop["lambda"]), rel=1e-12)


def test_root_strain_row_converges_to_beam_theory(cfg):
    """Static tip force F on the 4-mode model: root surface strain -> F l (h/2) / EI."""
    arm = rack.rack_arm(cfg, 4)
    F = 0.1
    q = np.linalg.solve(arm.K[1:, 1:], arm.Gw[1:, 0] * F)
    EI, l = beam_section(cfg.beam).EI, cfg.beam.length
    theory = F * l * cfg.beam.thickness / 2 / EI
    assert arm.strain[1:] @ q == pytest.approx(theory, rel=0.03)


def test_kalman_gain_solves_the_riccati_equation_and_the_observer_is_stable(cfg, model):
    A, C, L = model["A"], model["C"], model["L"]
    err = (np.eye(A.shape[0]) - L @ C) @ A       # current-estimator error dynamics
    assert np.max(np.abs(np.linalg.eigvals(err))) < 1.0
    Rm = fw.measurement_noise(cfg)
    assert Rm[0, 0] == pytest.approx(model["encoder_m_per_count"] ** 2 / 12)
    # an arbitrary positive Q: the gain from kalman_gain satisfies the DARE
    Q = np.eye(A.shape[0]) * 1e-10
    L2, P = fw.kalman_gain(A, Q, C, Rm)
    residual = A @ (P - P @ C.T @ np.linalg.solve(C @ P @ C.T + Rm, C @ P)) @ A.T + Q - P
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(P))
    assert L2 == pytest.approx(P @ C.T @ np.linalg.inv(C @ P @ C.T + Rm))


def test_pd_gains_place_the_configured_poles(cfg, model):
    poles = np.roots([1.0, model["Kd"], model["Kp"]])
    w, z = cfg.loop.pd_natural_frequency, cfg.loop.pd_damping_ratio
    assert np.abs(poles) == pytest.approx([w, w])
    assert -poles.real / np.abs(poles) == pytest.approx([z, z])


def test_drive_constants_and_bounds_come_from_the_config(cfg, model):
    assert model["encoder_m_per_count"] == pytest.approx(2 * np.pi * cfg.carriage.pinion_radius / cfg.sensors.encoder_cpr)
    assert model["supply_V"] == cfg.motor.supply_voltage and model["R"] == cfg.motor.resistance
    assert model["lambda"] == cfg.loop["lambda"] < model["lambda0"]
    assert model["lambda0"] == pytest.approx(rack.lambda0(rack.rack_arm(cfg, payload=fw.LAMBDA0_PAYLOAD)))


def test_lambda_at_or_above_lambda0_is_refused_unless_allowed(variant, cfg, model):
    lam0 = model["lambda0"]
    bad = _cfg(variant, **{"lambda": round(lam0 + 0.01, 3)})
    with pytest.raises(fw.UnstableZeroDynamics, match="lambda0") as exc:
        fw.firmware_model(bad)
    assert isinstance(exc.value, ValueError)
    allowed = fw.firmware_model(_cfg(variant, **{"lambda": round(lam0 + 0.01, 3), "allow_unstable": True}))
    assert allowed["lambda"] > allowed["lambda0"]


def test_reference_agrees_with_beam_inverse_dynamics(cfg, refs, beam_refs):
    """Two independent exact inverses: our FFT on the imaginary axis and beam's Bromwich line."""
    assert beam_refs["source"] == "beam.inverse_dynamics"
    assert np.max(np.abs(refs["y"] - beam_refs["y"])) < 1e-5 * cfg.task.stroke
    for key in ("yd", "ydd"):
        rms = np.sqrt(np.mean((refs[key] - beam_refs[key]) ** 2))
        assert rms < 1e-3 * np.max(np.abs(beam_refs[key])), key


def test_reference_ends_on_the_static_shape_and_pre_actuates(cfg, refs):
    EI, l = beam_section(cfg.beam).EI, cfg.beam.length
    k = cfg.task
    lam = cfg.loop["lambda"]
    static = exact._static_point(lam, EI, l) @ [k.stroke, k.force_amplitude, k.moment_amplitude]
    assert refs["y"][-1] == pytest.approx(static, rel=1e-6)
    # non-minimum-phase tip: the lambda point moves before the tip's move starts
    before = refs["t"] < k.move_start
    assert np.max(np.abs(refs["y"][before])) > 1e-4 * k.stroke
    assert refs["y_reduced"] == pytest.approx(fw.tip_profile(cfg, refs["t"])[0])
    assert refs["rms_difference"] == pytest.approx(np.sqrt(np.mean((refs["y"] - refs["y_reduced"]) ** 2)))


def test_reduced_generator_keeps_the_output_on_its_reference(cfg, refs):
    q, qd, f = fw.reduced_order_generator(cfg, refs["y"], refs["yd"], refs["ydd"], refs["t"])
    arm = rack.rack_arm(cfg)
    assert np.max(np.abs(q @ arm.cy - refs["y"])) < 1e-12
    # and f is the force of the model's first row: f = (M q'' + D q' + K q - Gw w)[0] is finite and bounded
    assert np.all(np.isfinite(f)) and np.max(np.abs(f)) < 50.0


def test_wrist_model_plus_the_payload_is_the_lumped_model(cfg):
    """The firmware's w is the wrench the payload exerts on the beam, F - M_p a_tip and
    M - J_p slope'': moving that inertia to the left-hand side must give the lumped model."""
    wrist = rack.rack_arm(cfg, payload="wrist")
    lumped = rack.rack_arm(cfg, payload="lumped")
    rows = np.stack([wrist.point(1.0), np.r_[0.0, wrist.modes.phi(1.0, 1) / wrist.length]])
    inertia = wrist.M + wrist.Gw @ np.diag([cfg.payload.mass, cfg.payload.inertia]) @ rows
    assert inertia == pytest.approx(lumped.M, rel=1e-12)
    assert wrist.K == pytest.approx(lumped.K) and wrist.Gw == pytest.approx(lumped.Gw)


@pytest.mark.parametrize("plant", ["modal", "fe"])
def test_closed_loop_tracks_the_tip_on_the_default_config(cfg, refs, plant):
    res = fw.closed_loop_check(cfg, refs=refs, plant=plant)
    assert res["fault_at"] is None
    assert res["tip_rms_fraction"] < 0.005          # 0.5 % of the stroke RMS
    assert abs(res["tip_final_error"]) < 0.005 * cfg.task.stroke
    assert res["peak_volts"] < cfg.motor.supply_voltage


def test_closed_loop_above_lambda0_trips_the_divergence_fault(variant, cfg):
    bad = _cfg(variant, **{"lambda": 0.7, "allow_unstable": True})
    res = fw.closed_loop_check(bad, refs=fw.firmware_references(bad, source="fft"))
    assert res["fault_at"] is not None and res["fault_at"] < bad.task.end_time
    after = res["t"] > res["fault_at"]
    assert np.all(res["volts"][after] == 0.0)


def test_both_law_diverges_at_lambda_03_and_holds_at_015(variant, cfg, beam_refs):
    """BOTH = u_ff + PD(y)/by has no inversion of the modes: PD on a point past the second mode's
    reach destabilises it. The eigenvalue check and a run against the FE plant agree."""
    high = _cfg(variant, **{"lambda": 0.3})
    assert fw.both_mode_stability(high) > 1.0
    assert cfg.loop["lambda"] == 0.15                            # the default is the stable one
    assert fw.both_mode_stability(cfg) < 0.0
    for c, diverges in ((high, True), (cfg, False)):
        refs = beam_refs if c is cfg else fw.firmware_references(c)
        res = fw.closed_loop_check(c, refs=refs, plant="fe", mode="both")
        assert (res["fault_at"] is not None) == diverges
        if not diverges:
            assert res["tip_rms_fraction"] < 0.001


def test_base_correction_on_top_of_the_exact_reference_counts_the_load_twice(cfg, refs):
    """The exact reference already holds the beam's deflection under the tip load; adding the
    statics correction to y_d shifts the tip by about that correction."""
    from flexarm import statics
    _, corr = statics.rack_base_correction(cfg)
    plain = fw.closed_loop_check(cfg, refs=refs)
    corrected = fw.closed_loop_check(cfg, refs=refs, correction=corr)
    assert corrected["tip_rms"] > 10 * plain["tip_rms"]
    assert abs(corrected["tip_final_error"] - corr[-1]) < 0.2 * abs(corr[-1])


def test_the_pre_check_runs_the_truth_arm_with_the_designs_firmware(cfg, beam_refs):
    """truth: the plant is another arm (heavier payload, weaker motor, friction, a step of
    latency), the firmware's model and references stay the design's; the modal plant takes the
    truth's physics but none of the rig's effects."""
    truth = {"payload.mass": 0.06, "motor.torque_constant": 0.046, "rig.coulomb_friction": 0.2,
             "rig.latency_steps": 1}
    plain = fw.closed_loop_check(cfg, refs=beam_refs, plant="fe", mode="both")
    other = fw.closed_loop_check(cfg, refs=beam_refs, plant="fe", mode="both", truth=truth)
    assert plain["truth"] == {} and other["truth"] == truth
    assert other["fault_at"] is None
    assert other["tip_rms"] > 1.5 * plain["tip_rms"]          # the mismatch costs tracking
    heavy = fw.closed_loop_check(cfg, refs=beam_refs, plant="modal", mode="both", truth={"payload.mass": 0.06})
    light = fw.closed_loop_check(cfg, refs=beam_refs, plant="modal", mode="both")
    assert heavy["tip_rms"] != light["tip_rms"] and heavy["truth"] == {"payload.mass": 0.06}
    with pytest.raises(ValueError, match="modal plant has none of the rig's effects"):
        fw.closed_loop_check(cfg, refs=beam_refs, plant="modal", truth={"rig.coulomb_friction": 0.2})
