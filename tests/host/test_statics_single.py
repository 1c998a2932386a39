"""flexarm.statics: the scalar single-problem path (_recursion_one, solve_default_one) against the
batched numpy path it duplicates for speed: recursion, G and solved set-points on both of Bicchi & Melchiorri's arms
and a spatial arm with twists, offsets and a prismatic joint."""

import math

import numpy as np
import pytest

from flexarm import statics as S
from flexarm.statics import scalar, so3

FIELDS = ("wrench", "torque", "joint_deflection", "link_deflection", "equivalent_rotation",
          "transforms", "pose", "G")


def arms(bicchi, spatial):
    cfg3, arm3 = bicchi(3)
    cfg5, arm5 = bicchi(5)
    return {"bicchi3": (arm3, np.array(cfg3.load.wrench)), "bicchi5": (arm5, np.array(cfg5.load.wrench)),
            "spatial": (spatial.arm, 20 * spatial.w)}


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("name", ["bicchi3", "bicchi5", "spatial"])
def test_single_recursion_equals_the_batched_one(bicchi, spatial, name):
    arm, w = arms(bicchi, spatial)[name]
    rng = np.random.default_rng(3)
    # large loads (rotations of ~0.1 rad), the example loads, and loads small enough that
    # R_flex uses the series branch (|dtheta|^2 < 1e-6)
    scales = np.concatenate((rng.uniform(0.2, 5.0, 8), [1.0, 1e-4]))
    Q = rng.uniform(-1.5, 1.5, (scales.size, arm.n))
    Wt = scales[:, None] * w * rng.uniform(0.5, 1.5, (scales.size, 6))
    batch = S.wrench_recursion_batch(arm, Q, Wt, jacobian=True)
    for b in range(scales.size):
        one = S.wrench_recursion(arm, Q[b], Wt[b], jacobian=True)
        ref = batch[b]
        for f in FIELDS:
            assert getattr(one, f).shape == getattr(ref, f).shape, f
            assert rel(getattr(one, f), getattr(ref, f)) <= 1e-12, (f, b)
        wB, G = scalar._recursion_one(arm, Q[b], Wt[b])
        assert rel(wB, ref.wrench[0]) <= 1e-12 and rel(G, ref.G) <= 1e-12
    small = S.wrench_recursion(arm, Q[-1], Wt[-1]).link_deflection[:, 3:]
    assert (small**2).sum(-1).max() < 1e-6                   # the series branch was exercised
    assert S.wrench_recursion(arm, Q[0], Wt[0]).G is None


def _rodrigues_resolution(t2):
    """Relative tolerance between the scalar (math) and array (numpy) Rodrigues coefficients.

    The series branch is the same arithmetic in both (a few roundings: 1e-15). Above it numpy's
    sin and cos need not be glibc's: with AVX-512 numpy takes SVML's (up to 4 ulp, glibc's < 1),
    so the two may differ by 5 ulp of sin t and cos t, which 1 - cos t and t - sin t cancel down
    to: at t^2 = 1e-6 that is 5 ulp(1) / 5e-7 = 1.1e-9 for (1 - cos t) / t^2."""
    t = np.sqrt(t2)
    series = t2 < 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        ulp_s, ulp_c = 5 * np.spacing(np.abs(np.sin(t))), 5 * np.spacing(np.abs(np.cos(t)))
        trig = np.stack([ulp_s / np.abs(np.sin(t)), ulp_c / np.abs(1 - np.cos(t)),
                         ulp_s / np.abs(t - np.sin(t))], -1)
    return 1e-15 + np.where(series[:, None], 0.0, trig)


def test_scalar_rodrigues_coefficients_equal_the_array_ones():
    t2 = np.array([0.0, 1e-12, 3e-7, 9.99e-7, 1e-6, 2e-6, 0.01, 1.0, 4.0])
    ref = np.stack(so3._rodrigues_coefficients(t2), -1)
    one = np.array([scalar._rodrigues_coefficients_1(float(x)) for x in t2])
    assert np.all(np.abs(one - ref) <= _rodrigues_resolution(t2) * np.abs(ref))


def _problems(arm, w_E, w_d, count, seed):
    s = np.random.default_rng(seed).uniform(0.2, 1.0, count)
    return s[:, None] * w_E, s[:, None] * w_d


@pytest.mark.parametrize("n, secondary", [(3, "none"), (5, "none"), (3, "nearest"), (5, "nearest")])
def test_single_solver_equals_the_batched_one_on_the_seed_arms(bicchi, n, secondary):
    cfg, arm = bicchi(n)
    P = S.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    kw = dict(tolerance=cfg.solver.tolerance, secondary=secondary,
              max_iterations=cfg.solver.max_iterations if secondary == "none" else 200)
    W_E, W_d = _problems(arm, np.array(cfg.load.wrench), np.array(cfg.task.wrench), 6, n)
    Q0 = np.random.default_rng(n).uniform(-0.05, 0.05, (6, n))
    Q, E, V, G, it, status = S.solve_default_batch(arm, Q0, W_E, W_d, P, **kw)
    assert (status == S.OK).all()
    for b in range(6):
        q, e, v, g, k, st = S.solve_default_one(arm, Q0[b], W_E[b], W_d[b], P, **kw)
        assert st == S.OK and k == it[b]
        assert np.abs(q - Q[b]).max() <= 1e-12 * max(1.0, np.abs(Q[b]).max())
        assert v < kw["tolerance"] and rel(g, G[b]) <= 1e-9


def test_single_solver_equals_the_batched_one_on_the_spatial_arm(spatial):
    arm = spatial.arm
    P = S.weighting_P(5.0, 2.0)
    rng = np.random.default_rng(11)
    for _ in range(4):
        w_E = 20 * spatial.w * rng.uniform(0.5, 1.5, 6)
        q_goal = spatial.q + rng.uniform(-0.05, 0.05, 4)
        w_d = S.base_wrench(arm, q_goal, w_E)
        Q, E, V, G, it, status = S.solve_default_batch(arm, spatial.q, w_E, w_d, P, length_scale=0.5)
        q, e, v, g, k, st = S.solve_default_one(arm, spatial.q, w_E, w_d, P, length_scale=0.5)
        assert st == status[0] == S.OK and k == it[0]
        assert np.abs(q - Q[0]).max() <= 1e-12
        assert np.allclose(q, q_goal, atol=1e-7)


def test_single_solver_reports_the_same_stuck_and_unconverged_cases(bicchi):
    cfg, arm = bicchi(3)
    P = S.weighting_P(1.0, 1.0)
    w_E = np.array(cfg.load.wrench)
    q0 = np.zeros(3)
    cases = [
        (S.base_wrench(arm, q0, w_E) + [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], {}),      # null
        (np.array(cfg.task.wrench) + [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], {}),             # descent
        (np.array(cfg.task.wrench), dict(max_iterations=2)),                          # limit
    ]
    for w_d, kw in cases:
        Q, E, V, G, it, status = S.solve_default_batch(arm, q0, w_E, w_d, P, **kw)
        q, e, v, g, k, st = S.solve_default_one(arm, q0, w_E, w_d, P, **kw)
        assert st == status[0] != S.OK and k == it[0]
        assert v == pytest.approx(V[0], rel=1e-9) and np.abs(q - Q[0]).max() <= 1e-12
    assert [S.solve_default_one(arm, q0, w_E, w_d, P, **kw)[-1] for w_d, kw in cases] == \
        [S.STUCK_NULL, S.STUCK_DESCENT, S.NOT_CONVERGED]


def test_correct_uses_the_single_path_and_reports_with_it(bicchi):
    """correct() (what `flexarm correct` runs) solves with solve_default_one: same set-points."""
    cfg, arm = bicchi(5)
    c = S.correct_config(cfg)
    P = S.weighting_P(cfg.solver.force_scale, cfg.solver.moment_scale)
    _, kw = S.solver_options(cfg, "default")
    q = S.solve_default_one(arm, np.zeros(5), np.array(cfg.load.wrench), np.array(cfg.task.wrench),
                            P, **kw)[0]
    assert np.array_equal(c.q_final, q)
    ref = S.wrench_recursion_batch(arm, q[None], np.array(cfg.load.wrench), jacobian=True)[0]
    assert rel(c.final.G, ref.G) <= 1e-12 and rel(c.final.pose, ref.pose) <= 1e-12
    assert math.isfinite(c.V_final) and c.V_final < cfg.solver.tolerance
