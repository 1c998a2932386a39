"""Model 1 (De Luca, Lucibello & Ulivi's spring link): equations, lambda0, zero dynamics, and the
key numbers of De Luca, Lucibello & Ulivi's Fig. 4-8 (closed loop, RK2 at 1 ms), checked by independent routes."""


import numpy as np
import pytest

from flexarm import config
from flexarm.inversion import deluca, general, spring_link as sl
from flexarm import paths

CONFIGS = paths.ROOT / "host" / "configs"


@pytest.fixture(scope="module")
def uniform():
    return config.load(CONFIGS / "deluca_uniform.toml")


@pytest.fixture(scope="module")
def heavy():
    return config.load(CONFIGS / "deluca_lambda0_1p5.toml")


@pytest.fixture(scope="module")
def runs(uniform, heavy):
    """De Luca's cases, RK2 at 1 ms, run once for the module."""
    out = {}
    for name, (file, lam) in deluca.FIGURES.items():
        cfg = uniform if file == "deluca_uniform.toml" else heavy
        arm, run = deluca.run_case(cfg, lam)
        out[name] = (cfg, arm, run, deluca.key_numbers(cfg, arm, run))
    return out


def test_uniform_link_has_lambda0_two_thirds_and_triple_inertia_gives_one(uniform):
    arm = sl.SpringLink.from_config(uniform)
    ln = uniform.link
    # the parts are uniform rods of the config
    assert ln.I2 == pytest.approx(ln.m2 * ln.l2**2 / 12) and ln.lc2 == pytest.approx(ln.l2 / 2)
    assert sl.lambda0(arm) == pytest.approx(2 / 3, rel=1e-12)
    tripled = sl.SpringLink(**{**arm.__dict__, "I2": 3 * arm.I2})
    assert sl.lambda0(tripled) == pytest.approx(1.0, rel=1e-12)


def test_heavy_config_has_lambda0_one_and_a_half(heavy):
    assert sl.lambda0(sl.SpringLink.from_config(heavy)) == pytest.approx(1.5, rel=1e-12)


@pytest.mark.parametrize("file", ["deluca_uniform.toml", "deluca_lambda0_1p5.toml"])
def test_lambda0_is_where_the_linearised_zero_dynamics_loses_stability(file):
    """Independent of the formula: bisect on the eigenvalues of the linearised zero dynamics."""
    arm = sl.SpringLink.from_config(config.load(CONFIGS / file))

    def stable(lam):
        return bool(np.all(sl.zero_dynamics_eigenvalues(arm.with_lambda(lam)).real < 0))

    lo, hi = 0.0, 5.0
    assert stable(lo) and not stable(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    assert lo == pytest.approx(sl.lambda0(arm), rel=1e-9)
    above = sl.zero_dynamics_eigenvalues(arm.with_lambda(1.001 * sl.lambda0(arm)))
    assert np.max(above.real) > 0 and np.all(np.abs(above.imag) < 1e-9)   # a real unstable pair


def test_output_weight_is_the_linearised_angle_to_the_point():
    l1, l2, lam = 0.4, 0.7, 0.6
    q2 = 1e-6
    alpha = np.arctan2(lam * l2 * np.sin(q2), l1 + lam * l2 * np.cos(q2))
    assert alpha / q2 == pytest.approx(sl.output_weight(l1, l2, lam), rel=1e-9)


def test_coriolis_terms_follow_from_the_inertia_matrix(uniform):
    """c_i = b_ij,k q_j' q_k' - 1/2 b_hk,i q_h' q_k', with the derivatives by finite differences."""
    arm = sl.SpringLink.from_config(uniform)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.normal(size=2), rng.normal(size=2)
        h = 1e-6
        dB = [(arm.inertia(q + h * e) - arm.inertia(q - h * e)) / (2 * h) for e in np.eye(2)]
        c = np.array([sum(dB[k][i, j] * qd[j] * qd[k] for j in range(2) for k in range(2))
                      - 0.5 * sum(dB[i][hh, k] * qd[hh] * qd[k] for hh in range(2) for k in range(2))
                      for i in range(2)])
        elastic = np.array([arm.f1 * qd[0], arm.k * q[1] + arm.f2 * qd[1]])
        assert arm.bias(q, qd) == pytest.approx(c + elastic, rel=1e-7, abs=1e-10)


def test_inversion_torque_matches_the_general_inversion_law_and_gives_the_output_acceleration(uniform):
    arm = sl.SpringLink.from_config(uniform, 0.45)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd, v = rng.normal(size=2), rng.normal(size=2), rng.normal()
        u = general.inversion_input(arm, q, qd, v)[0]
        assert sl.inversion_torque(arm, q, qd, v) == pytest.approx(u, rel=1e-10)
        qdd = general.forward_acceleration(arm, q, qd, u)
        assert arm.output_jacobian(q) @ qdd == pytest.approx([v], rel=1e-10)


def test_zero_dynamics_three_ways(uniform):
    """Closed form of De Luca, Lucibello & Ulivi, eq. 7's second row with y = y' = v = 0, and the general law."""
    arm = sl.SpringLink.from_config(uniform, 0.5)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q2, q2d = 0.3 * rng.normal(), rng.normal()
        z = sl.zero_dynamics(arm, q2, q2d)
        assert sl.unobservable_dynamics(arm, q2, q2d, 0.0, 0.0) == pytest.approx(z, rel=1e-10)
        q = np.array([-arm.p * q2, q2])          # y = q1 + p q2 = 0
        qd = np.array([-arm.p * q2d, q2d])
        u = general.inversion_input(arm, q, qd, 0.0)
        assert general.forward_acceleration(arm, q, qd, u)[1] == pytest.approx(z, rel=1e-9)


def test_generators_and_closed_loop_give_the_same_motion_in_nominal_conditions(uniform):
    arm = sl.SpringLink.from_config(uniform, 0.3)
    task = sl.task_from_config(uniform)
    closed = sl.simulate(arm, task, "closed", kp=400.0, kd=40.0)
    full = sl.simulate(arm, task, "full")
    reduced = sl.simulate(arm, task, "reduced")
    scale = np.max(np.abs(closed.u))
    for other in (full, reduced):
        assert np.max(np.abs(other.u - closed.u)) < 1e-3 * scale
        assert np.max(np.abs(other.q - closed.q)) < 1e-5
    # the reduced generator keeps y on the profile by construction, the full one by integration
    assert np.max(np.abs(reduced.output(arm, 0.3) - reduced.y_des)) < 1e-12
    assert np.max(np.abs(full.output(arm, 0.3) - full.y_des)) < 1e-5


@pytest.mark.parametrize("lam", [0.0, 0.6])
def test_rk2_at_1ms_agrees_with_the_dop853_reference(uniform, lam):
    """The step size does not change the figures: torque within 2 % of its peak, tip within 1e-4 rad."""
    arm, rk2 = deluca.run_case(uniform, lam)
    _, ref = deluca.run_case(uniform, lam, method="reference")
    assert np.max(np.abs(rk2.u - ref.u)) < 0.02 * np.max(np.abs(ref.u))
    assert np.max(np.abs(rk2.output(arm, 1.0) - ref.output(arm, 1.0))) < 1e-4


def test_output_follows_the_profile_and_tip_error_falls_as_lambda_grows(runs):
    errs = []
    for name in ("fig4", "fig5", "fig6"):
        n = runs[name][3]
        assert n["diverged_at"] is None
        assert n["output_error_max"] < 1e-5 * 0.36
        errs.append(n["tip_error_max"])
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.25 * errs[0]
    # vibration after the move is reduced a lot
    assert runs["fig6"][3]["tip_error_rms_after_move"] < 0.1 * runs["fig4"][3]["tip_error_rms_after_move"]


def test_torque_oscillates_about_the_rigid_arm_torque(runs):
    """De Luca: the torque oscillates about +-0.27 N m, the rigid arm's (a + 2c) * 4 rad/s^2."""
    for name in ("fig4", "fig5", "fig6"):
        cfg, arm, run, n = runs[name]
        assert (arm.a + 2 * arm.c) * cfg.task.accel == pytest.approx(0.27, abs=0.005)
        # lambda = 0 sees the spring's 35 rad/s swing over 1.65 periods per phase: not averaged out
        tol = 0.25 if name == "fig4" else 0.03
        assert n["mean_torque_accel"] == pytest.approx(n["rigid_torque_accel"], rel=tol)
        assert n["mean_torque_brake"] == pytest.approx(n["rigid_torque_brake"], rel=tol)
        assert n["peak_torque"] > 1.5 * abs(n["rigid_torque_accel"])   # it does oscillate


def test_lambda_above_lambda0_makes_the_torque_explode_within_the_move(runs, uniform):
    n = runs["unstable"][3]
    assert n["lambda"] > n["lambda0"]
    assert n["diverged_at"] is not None and n["diverged_at"] < uniform.task.duration / 2
    assert n["peak_torque"] > 100 * abs(n["rigid_torque_accel"])
    # the open-loop generators blow up the same way
    arm = sl.SpringLink.from_config(uniform, 1.0)
    for mode in ("full", "reduced"):
        r = sl.simulate(arm, sl.task_from_config(uniform), mode)
        assert r.diverged_at is not None and r.diverged_at < uniform.task.duration / 2


def test_lambda0_one_and_a_half_tracks_the_tip_exactly_and_lambda_06_saves_torque(runs):
    exact_tip, relaxed, uniform06 = runs["fig7"][3], runs["fig8"][3], runs["fig6"][3]
    assert exact_tip["tip_error_max"] < 1e-5 * 0.36
    assert relaxed["tip_error_max"] > 100 * exact_tip["tip_error_max"]
    assert relaxed["peak_torque"] < 0.6 * exact_tip["peak_torque"]
    # the torque requirement with lambda = 1 is not below the uniform arm's at lambda = 0.6
    assert exact_tip["peak_torque"] > 0.5 * uniform06["peak_torque"]
    # q2 swings against q1 at lambda = 1
    _, arm, run, _ = runs["fig7"]
    move = run.t < 0.3
    assert np.corrcoef(run.q[move, 1], run.q[move, 0])[0, 1] < 0


def test_deluca_figure_is_written(tmp_path, runs):
    from flexarm.inversion import plots
    _, arm, run, _ = runs["fig6"]
    plots.deluca_figure(arm, run, tmp_path / "fig6.png", "Fig. 6")
    assert (tmp_path / "fig6.png").stat().st_size > 10_000


def test_exact_angle_output_needs_and_gets_the_curvature_term(uniform):
    """With y = alpha (no linearisation) u* must include J' q': y'' = J q'' + J' q' equals v."""
    arm = sl.SpringLinkAngle(**sl.SpringLink.from_config(uniform, 0.5).__dict__)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, v = 0.5 * rng.normal(size=2), 3 * rng.normal(size=2), rng.normal()
        # the derivatives of the output by finite differences
        h = 1e-6
        J = (arm.output(q + [0, h]) - arm.output(q - [0, h])) / (2 * h)
        assert arm.output_jacobian(q)[0, 1] == pytest.approx(J[0], rel=1e-7)
        Jn = (arm.output_jacobian(q + [0, h])[0, 1] - arm.output_jacobian(q - [0, h])[0, 1]) / (2 * h)
        assert arm.output_curvature(q, qd)[0] == pytest.approx(Jn * qd[1] ** 2, rel=1e-6)
        u = general.inversion_input(arm, q, qd, v)
        qdd = general.forward_acceleration(arm, q, qd, u)
        ydd = arm.output_jacobian(q) @ qdd + arm.output_curvature(q, qd)
        assert ydd == pytest.approx([v], rel=1e-9)
    # and on De Luca's task the exact tip angle follows the profile
    arm1 = arm.with_lambda(0.5)
    run = sl.simulate(arm1, sl.task_from_config(uniform), "closed", kp=400.0, kd=40.0)
    alpha = run.q[:, 0] + arm1._g(run.q[:, 1])[0]
    assert np.max(np.abs(alpha - run.y_des)) < 1e-5


def test_remark5_one_parabolic_mode_gives_lambda0_four_fifths():
    """De Luca, Remark 5: a uniform flexible link (rotating about its hub) with one parabolic mode
    w = l xi^2 q has lambda0 = 4/5. Built in the general form and solved by the inversion law."""
    rhoA, l, k = 0.2, 0.5, 3.0
    xi, wq = np.polynomial.legendre.leggauss(40)
    xi, wq = 0.5 * (xi + 1), 0.5 * wq
    I_hub = rhoA * l**3 * (wq @ xi**2)            # rigid rotation
    b = rhoA * l**3 * (wq @ (xi * xi**2))         # coupling: angle times deflection l xi^2
    m = rhoA * l**3 * (wq @ xi**4)

    class OneMode:
        def __init__(self, lam):
            self.p = lam                           # angle to r = lam l: w(lam)/(lam l) = lam q
        def inertia(self, q):
            return np.array([[I_hub, b], [b, m]])
        def bias(self, q, qd):
            return np.array([0.0, k * q[1]])
        def input_matrix(self, q):
            return np.array([[1.0], [0.0]])
        def output(self, q):
            return np.array([q[0] + self.p * q[1]])
        def output_jacobian(self, q):
            return np.array([[1.0, self.p]])
        def output_curvature(self, q, qd):
            return np.zeros(1)

    def stiffening(lam):
        """q'' / q of the zero dynamics (y = y' = v = 0): negative while it oscillates."""
        arm = OneMode(lam)
        q = np.array([-arm.p * 1e-3, 1e-3])
        u = general.inversion_input(arm, q, np.zeros(2), 0.0)
        return general.forward_acceleration(arm, q, np.zeros(2), u)[1] / q[1]

    lo, hi = 0.1, 0.99
    assert stiffening(lo) < 0 < stiffening(hi)
    for _ in range(34):          # to ~5e-11: at lambda0 itself A = J D G vanishes (De Luca, eq. 10)
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stiffening(mid) < 0 else (lo, mid)
    assert lo == pytest.approx(4 / 5, rel=1e-9)
    with pytest.raises(general.DecouplingSingular):
        general.inversion_input(OneMode(4 / 5 * (1 + 1e-15)), np.zeros(2), np.zeros(2), 0.0)
