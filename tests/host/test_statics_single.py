"""flexarm.statics: the scalar single-problem recursion (_recursion_one) against the batched
numpy one it duplicates for speed, on both seed arms and a spatial arm with twists, offsets and
a prismatic joint."""

import numpy as np
import pytest

from flexarm import statics as S

from test_statics import Q_SPATIAL, W_SPATIAL, bicchi, spatial_arm

FIELDS = ("wrench", "torque", "joint_deflection", "link_deflection", "equivalent_rotation",
          "transforms", "pose", "G")


def arms():
    cfg3, arm3 = bicchi(3)
    cfg5, arm5 = bicchi(5)
    return {"bicchi3": (arm3, np.array(cfg3.load.wrench)), "bicchi5": (arm5, np.array(cfg5.load.wrench)),
            "spatial": (spatial_arm(), 20 * W_SPATIAL)}


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("name", ["bicchi3", "bicchi5", "spatial"])
def test_single_recursion_equals_the_batched_one(name):
    arm, w = arms()[name]
    rng = np.random.default_rng(3)
    # large loads (rotations of ~0.1 rad), the example loads, and loads small enough that
    # R_flex uses the series branch (|dtheta|^2 < 1e-6)
    scales = np.concatenate((rng.uniform(0.2, 5.0, 8), [1.0, 1e-4]))
    Q = rng.uniform(-1.5, 1.5, (scales.size, arm.n))
    Wt = scales[:, None] * w * rng.uniform(0.5, 1.5, (scales.size, 6))
    batch = S.wrench_recursion_batch(arm, Q, Wt, jacobian=True)
    for b in range(scales.size):
        one = S.wrench_recursion_eq19(arm, Q[b], Wt[b], jacobian=True)
        ref = batch[b]
        for f in FIELDS:
            assert getattr(one, f).shape == getattr(ref, f).shape, f
            assert rel(getattr(one, f), getattr(ref, f)) <= 1e-12, (f, b)
        wB, G = S._recursion_one(arm, Q[b], Wt[b])
        assert rel(wB, ref.wrench[0]) <= 1e-12 and rel(G, ref.G) <= 1e-12
    small = S.wrench_recursion_eq19(arm, Q[-1], Wt[-1]).link_deflection[:, 3:]
    assert (small**2).sum(-1).max() < 1e-6                   # the series branch was exercised
    assert S.wrench_recursion_eq19(arm, Q[0], Wt[0]).G is None


def test_scalar_rodrigues_coefficients_equal_the_array_ones():
    t2 = np.array([0.0, 1e-12, 3e-7, 9.99e-7, 1e-6, 2e-6, 0.01, 1.0, 4.0])
    ref = np.stack(S._rodrigues_coefficients(t2), -1)
    one = np.array([S._rodrigues_coefficients_1(float(x)) for x in t2])
    assert np.allclose(one, ref, rtol=1e-15, atol=0)
