"""Small rigid-body helpers: SO(3) rotations, cross-product matrices, the wrench transform.

All work on stacks (..., 3) / (..., 3, 3)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["skew", "rot_z", "rot_x", "rotation_flex", "rotation_vector", "wrench_transform"]


def _skew_basis() -> np.ndarray:
    L = np.zeros((3, 3, 3))
    L[0, 1, 2], L[0, 2, 1] = -1.0, 1.0
    L[1, 0, 2], L[1, 2, 0] = 1.0, -1.0
    L[2, 0, 1], L[2, 1, 0] = -1.0, 1.0
    return L.reshape(3, 9)


_SKEW = _skew_basis()  # skew(v) = (v @ _SKEW).reshape(3, 3): one product instead of six stores


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(v) @ x == v x x."""
    v = np.asarray(v, dtype=float)
    return (v @ _SKEW).reshape(v.shape[:-1] + (3, 3))


def _ez_cross(v):
    """e_z x v."""
    out = np.zeros(v.shape)
    out[..., 0] = -v[..., 1]
    out[..., 1] = v[..., 0]
    return out


def _mv(R, v):
    """R @ v for stacks of matrices and vectors."""
    return (R @ v[..., None])[..., 0]


def _T(R):
    return R.swapaxes(-1, -2)


_RZ_C = np.diag([1.0, 1.0, 0.0])
_RZ_S = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
_RZ_1 = np.diag([0.0, 0.0, 1.0])


def rot_z(angle) -> np.ndarray:
    a = np.asarray(angle, dtype=float)[..., None, None]
    return np.cos(a) * _RZ_C + np.sin(a) * _RZ_S + _RZ_1


def rot_x(angle) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(c) + (3, 3))
    R[..., 0, 0], R[..., 1, 1], R[..., 1, 2], R[..., 2, 1], R[..., 2, 2] = 1.0, c, -s, s, c
    return R


def _rodrigues_coefficients(t2):
    """sin t / t, (1 - cos t)/t^2, (t - sin t)/t^3 as functions of t^2, with series near 0."""
    small = t2 < 1e-6
    if not small.any():
        t = np.sqrt(t2)
        st = np.sin(t)
        return st / t, (1 - np.cos(t)) / t2, (t - st) / (t2 * t)
    t2s = np.where(small, 1.0, t2)
    t = np.sqrt(t2s)
    a = np.where(small, 1 - t2 / 6 + t2**2 / 120, np.sin(t) / t)
    b = np.where(small, 0.5 - t2 / 24 + t2**2 / 720, (1 - np.cos(t)) / t2s)
    c = np.where(small, 1 / 6 - t2 / 120 + t2**2 / 5040, (t - np.sin(t)) / (t2s * t))
    return a, b, c


_I3 = np.eye(3)


def rotation_flex(dtheta: np.ndarray) -> np.ndarray:
    """R_flex: rotation about the axis of dtheta by |dtheta| (Bicchi & Melchiorri sec. 4.1, Rodrigues)."""
    return _rotation_and_jacobian(np.asarray(dtheta, dtype=float))[0]


def _rotation_and_jacobian(dtheta: np.ndarray):
    """R_flex(theta) and its tangent J, d R_flex = skew(J dtheta) R_flex (left Jacobian of SO(3))."""
    a, b, c = _rodrigues_coefficients((dtheta * dtheta).sum(-1))
    K = skew(dtheta)
    K2 = K @ K
    a, b, c = a[..., None, None], b[..., None, None], c[..., None, None]
    return _I3 + a * K + b * K2, _I3 + b * K + c * K2


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Inverse of rotation_flex for one matrix (angles below pi)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    t = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return v * (0.5 if t < 1e-8 else t / (2.0 * math.sin(t)))


def wrench_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """^B K_E of eq. 12/18: [[R, 0], [skew(p) R, R]] maps (f, m) about E's origin to B."""
    K = np.zeros((6, 6))
    K[:3, :3] = R
    K[3:, 3:] = R
    K[3:, :3] = skew(p) @ R
    return K
