"""flexarm.statics: the recursive compliance model against Bicchi & Melchiorri's tables, finite differences,
closed-form cantilevers and an independent finite-element frame model; the correction solvers."""

import dataclasses
import math
import re

import numpy as np
import pytest

from flexarm import config, statics as S
from flexarm import paths

ROOT = paths.ROOT
CONFIGS = ROOT / "host" / "configs"


# ---------------------------------------------------------------------------------------------
# Table 1.a and 2.a (initial data at the encoder set-points 0), Table 2.b's rotations.
#
# Printed to 4 decimals. With EJ and the joint compliance of the configs (identified from these
# very numbers, 2 parameters for 43 numbers: test_config_parameters_are_the_least_squares_fit)
# every entry lands within one unit of its last printed digit (max 0.68).
UNIT = 1e-4

TABLE_1A = dict(
    pose=[[0.9933, -0.1156, 2.9885], [0.1156, 0.9933, 0.2513]],
    error=[1.1561, 0.0670, 0.0, 0.0, 0.0, 0.0251],
    rotation=[3.4962, 2.2134, 0.9288],
)
TABLE_2A = dict(
    pose=[[0.9540, -0.2998, 4.8719], [0.2998, 0.9540, 1.0526]],
    wrench=[-2.9975, 9.5402, 0.0, 0.0, 0.0, 49.6342],
    error=[2.9975, 0.4598, 0.0, 0.0, 0.0, 0.3657],
    rotation=[6.0317, 4.7724, 3.4963, 2.2134, 0.9288],
)
# Table 2.b: the paper's final set-points and the equivalent rotations there. (Table 1.b repeats
# Table 1.a's rotations, 3.4962 ..., although its set-points bend the arm: at them this model
# gives 3.4981 for link 1, as the paper's Table 2.b does for the same link, 3.4983.)
TABLE_2B = dict(q_deg=[-2.7892, -5.4324, -4.5501, -2.9964, -1.7230],
                rotation=[6.0674, 4.7829, 3.4983, 2.2136, 0.9288])


def _printed_deviations(arm3, arm5, w3, w5, wd3, wd5):
    """Model minus paper for every number of Tables 1.a, 2.a and the rotations of 2.b."""
    out = []
    for arm, w, wd, table in ((arm3, w3, wd3, TABLE_1A), (arm5, w5, wd5, TABLE_2A)):
        st = S.wrench_recursion(arm, np.zeros(arm.n), w)
        out.append((st.pose[np.ix_([0, 1], [0, 1, 3])] - table["pose"]).ravel())
        if "wrench" in table:
            out.append(st.wrench[0] - table["wrench"])
        out.append(np.array(wd) - st.wrench[0] - table["error"])
        out.append(np.degrees(st.equivalent_rotation) - table["rotation"])
    st = S.wrench_recursion(arm5, np.radians(TABLE_2B["q_deg"]), w5)
    out.append(np.degrees(st.equivalent_rotation) - TABLE_2B["rotation"])
    return np.concatenate(out)


def _seed_arms(bicchi, EJ=None, compliance=None):
    """Both of Bicchi & Melchiorri's arms, with EJ and the joint compliance replaced when given."""
    arms = []
    for n in (3, 5):
        cfg, arm = bicchi(n)
        if EJ is not None:
            arm = S.Arm([dataclasses.replace(j, EJy=EJ, EJz=EJ, compliance=compliance) for j in arm.joints])
        arms.append((arm, np.array(cfg.load.wrench), np.array(cfg.task.wrench)))
    (a3, w3, d3), (a5, w5, d5) = arms
    return a3, a5, w3, w5, d3, d5


def test_every_printed_number_of_the_seed_tables_within_one_unit(bicchi):
    dev = _printed_deviations(*_seed_arms(bicchi))
    assert dev.size == 43          # 15 of Table 1.a, 23 of Table 2.a, 5 rotations of Table 2.b
    assert np.abs(dev).max() <= UNIT, np.round(dev / UNIT, 2)


def test_config_parameters_are_the_least_squares_fit(bicchi):
    # EJ and k_c identified from the printed numbers, started from the nominal 805 N m^2 and
    # 1e-3 rad/(N m): the configs carry the result, rounded
    from scipy.optimize import least_squares
    fit = least_squares(lambda p: _printed_deviations(*_seed_arms(bicchi, p[0], p[1] * 1e-3)) / UNIT, [805.0, 1.0])
    _, arm = bicchi(5)
    assert abs(fit.x[0] - arm.joints[0].EJz) < 0.005
    assert abs(fit.x[1] * 1e-3 - arm.joints[0].compliance) < 5e-9
    nominal = _printed_deviations(*_seed_arms(bicchi, 805.0, 1e-3))
    assert np.abs(nominal).max() > 2 * UNIT           # why the nominal values are not used


def test_no_recursive_model_can_print_both_tables_exactly(bicchi):
    # links 3..5 of the 5-DOF arm carry exactly the loads of links 1..3 of the 3-DOF arm at
    # q = 0 (the recursion starts at the tip), yet the paper prints 3.4962 and 3.4963 for them
    a3, a5, w3, w5, _, _ = _seed_arms(bicchi)
    r3 = S.wrench_recursion(a3, np.zeros(3), w3).equivalent_rotation
    r5 = S.wrench_recursion(a5, np.zeros(5), w5).equivalent_rotation
    assert np.array_equal(r3, r5[2:])
    assert TABLE_1A["rotation"][0] != TABLE_2A["rotation"][2]


@pytest.mark.parametrize("n, table", [(3, TABLE_1A), (5, TABLE_2A)])
def test_initial_tables_of_the_seed(bicchi, n, table):
    cfg, arm = bicchi(n)
    st = S.wrench_recursion(arm, np.zeros(n), cfg.load.wrench)
    pose = st.pose[np.ix_([0, 1], [0, 1, 3])]
    assert np.abs(pose - table["pose"]).max() <= UNIT
    assert st.pose[2, 2] == pytest.approx(1.0) and abs(st.pose[2, 3]) < 1e-15
    if "wrench" in table:
        assert np.abs(st.wrench[0] - table["wrench"]).max() <= UNIT
    e = np.array(cfg.task.wrench) - st.wrench[0]
    assert np.abs(e - table["error"]).max() <= UNIT
    dev = np.abs(np.degrees(st.equivalent_rotation) - table["rotation"])
    assert np.all(dev <= UNIT), dev


def test_equivalent_rotation_is_joint_plus_link_end_rotation(bicchi):
    cfg, arm = bicchi(3)
    st = S.wrench_recursion(arm, np.radians([3.0, -7.0, 11.0]), cfg.load.wrench)
    # planar, z-axes parallel: the rotations add up to the tip orientation minus the set-points
    tip = math.atan2(st.pose[1, 0], st.pose[0, 0])
    assert tip == pytest.approx(np.radians(7.0) + st.equivalent_rotation.sum(), abs=1e-14)
    # distal joint: torque is the tip force times the deformed lever, within 0.1 %
    assert st.torque[2] == pytest.approx(10.0 * 1.0, rel=1e-3)


def central_G(arm, q, w, h):
    cols = []
    for k in range(arm.n):
        dq = np.zeros(arm.n)
        dq[k] = h
        cols.append((S.base_wrench(arm, q + dq, w) - S.base_wrench(arm, q - dq, w)) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("case", ["planar5", "spatial"])
def test_analytic_G_matches_central_differences(bicchi, spatial, case):
    if case == "planar5":
        cfg, arm = bicchi(5)
        q, w = np.radians([-2.0, 4.0, -1.0, 3.0, 6.0]), np.array(cfg.load.wrench)
    else:
        arm, q, w = spatial.arm, spatial.q, spatial.w * 20
    G = S.jacobian_G(arm, q, w)
    Gfd = central_G(arm, q, w, 1e-5)
    assert np.linalg.norm(G - Gfd) / np.linalg.norm(G) <= 1e-6
    # the paper's sec. 4.2 approximation (dK_kin/dq only) is measurably different: the
    # deflection terms matter, so a test that confused the two would fail
    rigid = S.Arm(tuple(S.Joint(j.type, j.a, j.alpha, j.d, j.theta) for j in arm.joints))
    st = S.wrench_recursion(arm, q, w)
    assert np.linalg.norm(S.jacobian_G(rigid, q, st.wrench[-1]) - G) / np.linalg.norm(G) > 1e-4


def test_K_BE_product_is_the_wrench_transform_of_the_deformed_pose(spatial):
    arm = spatial.arm
    st = S.wrench_recursion(arm, spatial.q, spatial.w)
    K = st.K_BE
    assert np.allclose(K, S.wrench_transform(st.pose[:3, :3], st.pose[:3, 3]), atol=1e-13)
    assert np.allclose(K @ spatial.w, st.wrench[0], atol=1e-12)
    R, p = st.pose[:3, :3], st.pose[:3, 3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-14) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.linalg.norm(p) > 0.5


@pytest.mark.parametrize("axis", range(6))
def test_single_cantilever_loaded_along_each_axis(axis):
    """Eq. 11 against the textbook cantilever, one unit load component at a time."""
    L, EA, EJy, EJz, GJ = 0.8, 3e6, 40.0, 70.0, 25.0
    arm = S.Arm((S.Joint("revolute", a=L, alpha=0.0, d=0.0, theta=0.0, compliance=0.0,
                         EA=EA, EJy=EJy, EJz=EJz, GJo=GJ),))
    w = np.zeros(6)
    w[axis] = 1e-3                      # small: the model's rotation is exact, the textbook linear
    st = S.wrench_recursion(arm, [0.0], w)
    f, m = w[:3], w[3:]
    expect_d = [L * f[0] / EA, L**3 * f[1] / (3 * EJz) + L**2 * m[2] / (2 * EJz),
                L**3 * f[2] / (3 * EJy) - L**2 * m[1] / (2 * EJy)]
    expect_t = [L * m[0] / GJ, -L**2 * f[2] / (2 * EJy) + L * m[1] / EJy,
                L**2 * f[1] / (2 * EJz) + L * m[2] / EJz]
    assert np.allclose(st.link_deflection[0], expect_d + expect_t, rtol=1e-12, atol=0)
    # and the deformed pose carries them (translation up to the rounding of L + dd)
    dp = st.pose[:3, 3] - [L, 0.0, 0.0]
    assert np.allclose(dp, expect_d, rtol=1e-9, atol=4 * np.finfo(float).eps * L)
    assert np.allclose(S.rotation_vector(st.pose[:3, :3]), expect_t, rtol=1e-9, atol=1e-20)


# ---------------------------------------------------------------------------------------------
# Independent check: a linear finite-element frame model of the same arm.

def beam_stiffness_local(L, EA, EJy, EJz, GJ):
    """12x12 Euler-Bernoulli frame element, dofs (u, v, w, rx, ry, rz) at both ends, x along it."""
    K = np.zeros((12, 12))
    for i, j, k in ((0, 6, EA / L), (3, 9, GJ / L)):
        K[np.ix_([i, j], [i, j])] += k * np.array([[1, -1], [-1, 1]])
    a, b, c = 12 * EJz / L**3, 6 * EJz / L**2, EJz / L
    K[np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] += np.array(
        [[a, b, -a, b], [b, 4 * c, -b, 2 * c], [-a, -b, a, -b], [b, 2 * c, -b, 4 * c]])
    a, b, c = 12 * EJy / L**3, 6 * EJy / L**2, EJy / L
    K[np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] += np.array(
        [[a, -b, -a, -b], [-b, 4 * c, b, 2 * c], [-a, b, a, b], [-b, 2 * c, b, 4 * c]])
    return K


def dh_frames(arm, q):
    """Rigid frames 0..n, written out again from the DH definition (not the library's)."""
    T = [np.eye(4)]
    for j, qi in zip(arm.joints, q):
        th = j.theta + (qi if j.type == "revolute" else 0.0)
        d = j.d + (qi if j.type == "prismatic" else 0.0)
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(j.alpha), math.sin(j.alpha)
        A = np.array([[ct, -st * ca, st * sa, j.a * ct], [st, ct * ca, -ct * sa, j.a * st],
                      [0, sa, ca, d], [0, 0, 0, 1]])
        T.append(T[-1] @ A)
    return T


def fe_tip_displacement(arm, q, w_E):
    """Tip (translation, rotation) of the linear FE model under ^E w, in the base frame."""
    n = arm.n
    T = dh_frames(arm, q)
    ndof = 6 * n + n
    K = np.zeros((ndof, ndof))
    for k in range(1, n + 1):
        j = arm.joints[k - 1]
        O_prev, z_prev = T[k - 1][:3, 3], T[k - 1][:3, 2]
        R = T[k][:3, :3]
        P = T[k][:3, 3] - j.a * R[:, 0]                 # beam root, after the rigid offset
        M = np.zeros((12, ndof))
        E = np.zeros(6)
        if j.type == "revolute":
            E[3:] = z_prev
        else:
            E[:3] = z_prev
        r = P - O_prev
        Tr = np.eye(6)
        Tr[:3, 3:] = -S.skew(r)                         # u_P = u_O + theta_O x r
        if k > 1:
            M[:6, 6 * (k - 2):6 * (k - 1)] = Tr
        M[:6, 6 * n + k - 1] = Tr @ E
        M[6:, 6 * (k - 1):6 * k] = np.eye(6)
        Lam = np.kron(np.eye(4), R.T)
        Ke = Lam.T @ beam_stiffness_local(j.a, j.EA, j.EJy, j.EJz, j.GJo) @ Lam
        K += M.T @ Ke @ M
        K[6 * n + k - 1, 6 * n + k - 1] += 1.0 / j.compliance
    Rn = T[n][:3, :3]
    load = np.zeros(ndof)
    load[6 * (n - 1):6 * n] = np.concatenate((Rn @ w_E[:3], Rn @ w_E[3:]))
    u = np.linalg.solve(K, load)
    return u[6 * (n - 1):6 * n - 3], u[6 * n - 3:6 * n]


def model_tip_displacement(arm, q, w_E):
    st = S.wrench_recursion(arm, q, w_E)
    rigid = arm.rigid_pose(q)
    return st.pose[:3, 3] - rigid[:3, 3], S.rotation_vector(st.pose[:3, :3] @ rigid[:3, :3].T)


def test_spatial_deflection_matches_a_finite_element_frame_model(spatial):
    arm = spatial.arm
    assert np.allclose(arm.rigid_pose(spatial.q), dh_frames(arm, spatial.q)[-1], atol=1e-14)
    rel = []
    for s in (1e-3, 1e-2):
        d_fe, t_fe = fe_tip_displacement(arm, spatial.q, s * spatial.w)
        d_m, t_m = model_tip_displacement(arm, spatial.q, s * spatial.w)
        x_fe, x_m = np.concatenate((d_fe, t_fe)), np.concatenate((d_m, t_m))
        rel.append(np.linalg.norm(x_m - x_fe) / np.linalg.norm(x_fe))
        theta = np.linalg.norm(t_fe)
    # the FE model is linear, the recursion keeps finite rotations: they differ at second order,
    # so the relative difference is O(rotation) and grows linearly with the load (a wrong linear
    # term would give a load-independent relative difference instead)
    assert theta < 1e-3 and rel[1] < theta
    assert 9 < rel[1] / rel[0] < 11


# ---------------------------------------------------------------------------------------------
# Solvers.

@pytest.mark.parametrize("n", [3, 5])
def test_default_solver_reaches_the_task_in_few_iterations(bicchi, n):
    cfg, arm = bicchi(n)
    c = S.correct_config(cfg)
    assert c.method == "default" and c.iterations <= 20 and c.V_final < 1e-6
    R, p = c.final.pose[:3, :3], c.final.pose[:3, 3]
    assert np.abs(R - np.eye(3)).max() < 5e-5                  # identity to 4 decimals
    assert abs(p[0] - n) < 5e-5                                 # x = 3.0000 / 5.0000
    assert c.family_dimension == n - 2                          # planar: orientation and x fixed
    # it is a real solution of the forward model, not just a small V in the solver's bookkeeping
    st = S.wrench_recursion(arm, c.q_final, cfg.load.wrench)
    assert np.abs(np.array(cfg.task.wrench) - st.wrench[0]).max() < 1e-5


@pytest.mark.parametrize("n", [3, 5])
def test_bicchi_solver_converges_and_is_slower(bicchi, n):
    cfg, arm = bicchi(n)
    descent = S.correct_config(cfg, "bicchi")
    default = S.correct_config(cfg)
    assert descent.V_final < cfg.solver.bicchi_tolerance
    assert descent.iterations >= default.iterations - 2
    assert abs(descent.final.pose[0, 3] - n) < 1e-2
    if n == 5:
        assert descent.iterations > 5 * default.iterations


@pytest.mark.parametrize("n, q_deg", [(3, [-1.9043, -2.4893, -2.2469]),
                                      (5, [-2.7892, -5.4324, -4.5501, -2.9964, -1.7230])])
def test_papers_final_setpoints_lie_on_the_solution_set(bicchi, n, q_deg):
    cfg, arm = bicchi(n)
    st = S.wrench_recursion(arm, np.radians(q_deg), cfg.load.wrench)
    e = np.array(cfg.task.wrench) - st.wrench[0]
    assert np.abs(e).max() < 2e-4
    # ...and they are not our solution: the family has other members
    ours = S.correct_config(cfg).q_final
    assert np.abs(np.degrees(ours) - q_deg).max() > 0.1


def test_nearest_secondary_gives_the_nearest_solution(bicchi):
    cfg, arm = bicchi(5)
    P = S.weighting_P(1.0, 1.0)
    w_E, w_d = np.array(cfg.load.wrench), np.array(cfg.task.wrench)
    plain = S.solve_default(arm, np.zeros(5), w_E, w_d, P)
    near = S.solve_default(arm, np.zeros(5), w_E, w_d, P, secondary="nearest", max_iterations=200)
    assert near.V_final < 1e-12
    assert np.linalg.norm(near.q_final) < np.linalg.norm(plain.q_final)
    # first-order optimality: q - q_ref is orthogonal to the solution set (in the row space of G)
    G = near.final.G[[0, 1, 5]]
    _, s, Vt = np.linalg.svd(G)
    row = Vt[:2]
    r = near.q_final
    assert np.linalg.norm(r - row.T @ (row @ r)) < 1e-8 * np.linalg.norm(r)
    # and a feasible neighbour along the solution set is farther away
    paper = np.radians([-2.7892, -5.4324, -4.5501, -2.9964, -1.7230])
    assert np.linalg.norm(near.q_final) < np.linalg.norm(paper)


@pytest.mark.parametrize("n", [3, 5])
def test_nearest_converges_from_set_points_away_from_zero(bicchi, n):
    # the paper's tasks put the arm on its stretched workspace boundary, where the solution set
    # bends strongly: a first-order null-space iteration mostly failed from +-0.1 rad
    cfg, arm = bicchi(n)
    P = S.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    w_E, w_d = np.array(cfg.load.wrench), np.array(cfg.task.wrench)
    rng = np.random.default_rng(n)
    for _ in range(8):
        q0 = rng.uniform(-0.3, 0.3, n)
        q, e, V, G, it, status = S.solve_default_one(arm, q0, w_E, w_d, P, secondary="nearest",
                                                     max_iterations=40)
        assert status == S.OK and V < 1e-12
        # first-order optimality: q - q0 lies in the row space of P^(1/2) G (normal to the set)
        A = np.sqrt(np.diag(P))[:, None] * G
        _, s, Vt = np.linalg.svd(A)
        row = Vt[: int(np.sum(s > s[0] * 1e-9))]
        d = q - q0
        # the solver stops once its own |Z^T d| <= q_tolerance (1e-10, solve_default_one's default)
        # with Z from the SVD of the same matrix; the complementary projector here gives that
        # number again up to the round-off of two products with orthonormal rows, n eps |d|
        # (measured up to 0.87e-10: the stop is what decides, not the recomputation)
        assert np.linalg.norm(d - row.T @ (row @ d)) <= 1e-10 + n * np.finfo(float).eps * np.linalg.norm(d)
        # a minimum, not a saddle: the plain method's solution and feasible neighbours (a step
        # along the null space, restored by the plain method) are farther from q0
        plain = S.solve_default_one(arm, q0, w_E, w_d, P)[0]
        assert np.linalg.norm(d) <= np.linalg.norm(plain - q0) + 1e-9
        for z in Vt[row.shape[0]:]:
            for step in (-1e-2, 1e-2):
                nb, _, Vn, _, _, st = S.solve_default_one(arm, q + step * z, w_E, w_d, P)
                assert st == S.OK and np.linalg.norm(nb - q0) >= np.linalg.norm(d) - 1e-9


def test_stuck_case_is_detected_not_returned(bicchi):
    cfg, arm = bicchi(3)
    P = S.weighting_P(1.0, 1.0)
    w_E = np.array(cfg.load.wrench)
    q0 = np.zeros(3)
    # a planar arm cannot change the out-of-plane force: P e in Null(G^T), e != 0
    w_d = S.base_wrench(arm, q0, w_E) + [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    for method in ("default", "bicchi"):
        with pytest.raises(S.StuckError, match="Null") as info:
            S.correct(arm, q0, w_E, w_d, P, method)
        assert info.value.V == pytest.approx(0.5)
    # an in-plane error plus an unreachable part: the solver descends, then reports the minimum
    w_d2 = np.array(cfg.task.wrench) + [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    with pytest.raises(S.StuckError) as info:
        S.correct(arm, q0, w_E, w_d2, P)
    assert info.value.V == pytest.approx(0.5, rel=1e-6)


def test_batched_solver_equals_one_by_one(bicchi):
    cfg, arm = bicchi(5)
    P = S.weighting_P(1.0, 1.0)
    scale = np.array([0.3, 0.7, 1.0])
    W_E = scale[:, None] * np.array(cfg.load.wrench)
    W_d = scale[:, None] * np.array(cfg.task.wrench)
    Q, E, V, G, it, status = S.solve_default_batch(arm, np.zeros((3, 5)), W_E, W_d, P)
    assert (status == S.OK).all()
    for b in range(3):
        one = S.solve_default(arm, np.zeros(5), W_E[b], W_d[b], P)
        assert np.allclose(one.q_final, Q[b], atol=1e-12) and one.iterations == it[b]


def test_schedule_corrections_solve_every_sample(bicchi):
    cfg, arm = bicchi(5)
    sc = S.dh_joint_corrections(cfg)
    assert sc.t[0] == 0.0 and sc.t[-1] == pytest.approx(1.2) and np.allclose(np.diff(sc.t), 0.01)
    assert sc.units == ("rad",) * 5
    assert np.allclose(sc.q_corrected[0], 0.0)                  # no load, no correction
    for k in (13, 50, 100, 110, 120):                           # the ramp, then the hold to 1.2 s
        s = min(sc.t[k], 1.0)
        st = S.wrench_recursion(arm, sc.q_corrected[k], s * np.array(cfg.load.wrench))
        assert np.abs(s * np.array(cfg.task.wrench) - st.wrench[0]).max() < 1e-5
    assert np.allclose(sc.q_corrected[-1], S.correct_config(cfg).q_final, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Rack arm correction table.

def closed_form(cfg, F, M, drive=0.0):
    b = cfg.beam
    EI = b.youngs_modulus * b.width * b.thickness**3 / 12
    l, x = b.length, cfg.loop["lambda"] * b.length
    return -(drive * F + F * l**3 / (3 * EI) + M * l**2 / (2 * EI)
             - F * x**2 * (3 * l - x) / (6 * EI) - M * x**2 / (2 * EI))


def test_rack_correction_matches_closed_form_on_the_loop_grid():
    cfg = config.load(CONFIGS / "default.toml")
    t, dx = S.rack_base_correction(cfg)
    dt = cfg.loop.sample_period
    assert t[0] == 0.0 and t[-1] == pytest.approx(cfg.task.end_time) and np.allclose(np.diff(t), dt)
    task = cfg.task
    F = np.clip((t - task.force_onset) / task.force_rise, 0, 1) * task.force_amplitude
    M = np.clip((t - task.moment_onset) / task.moment_rise, 0, 1) * task.moment_amplitude
    expect = closed_form(cfg, F, M)
    assert np.abs(dx - expect).max() <= 1e-9 * np.abs(expect).max()
    assert np.all(dx[t < min(task.force_onset, task.moment_onset)] == 0.0)
    assert dx[-1] < -1e-3                               # millimetres: not a vanishing table


def test_rack_correction_with_drive_compliance_and_base_output(tmp_path):
    text = (CONFIGS / "default.toml").read_text()
    text = text.replace("[motor]", "[drive]\ncompliance = 2e-5\n\n[motor]", 1)
    text, count = re.subn(r"^lambda = .*$", "lambda = 0.0", text, flags=re.M)
    assert count == 1
    p = tmp_path / "rack.toml"
    p.write_text(text)
    cfg = config.load(p)
    t, dx = S.rack_base_correction(cfg)
    F, M = cfg.task.force_amplitude, cfg.task.moment_amplitude
    b = cfg.beam
    EI = b.youngs_modulus * b.width * b.thickness**3 / 12
    # the wrist force turns with the tip: the drive carries F cos(tip rotation)
    tip_rotation = F * b.length**2 / (2 * EI) + M * b.length / EI
    F_drive = F * math.cos(tip_rotation)
    expect = -(2e-5 * F_drive + F * b.length**3 / (3 * EI) + M * b.length**2 / (2 * EI))
    assert dx[-1] == pytest.approx(expect, rel=1e-9)
    assert dx[-1] == pytest.approx(closed_form(cfg, F, M, drive=2e-5), rel=tip_rotation**2)


def test_default_solver_on_the_spatial_arm_with_a_prismatic_joint(spatial):
    """A reachable 6-D task (the wrench at other set-points) is recovered to machine precision."""
    arm = spatial.arm
    P = S.weighting_P(5.0, 2.0)
    w_E = 20 * spatial.w
    q_goal = spatial.q + np.array([0.05, -0.02, 0.04, -0.03])
    w_d = S.base_wrench(arm, q_goal, w_E)
    c = S.solve_default(arm, spatial.q, w_E, w_d, P, length_scale=0.5)
    assert c.V_final < 1e-12 and c.iterations <= 8
    # 4 joints, rank 4: locally unique, so the goal itself is found
    assert c.family_dimension == 0
    assert np.allclose(c.q_final, q_goal, atol=1e-7)
