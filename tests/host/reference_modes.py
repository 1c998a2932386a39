"""Test-only reference: our own solution of the clamped-free frequency equation with tip mass and
inertia, the independent cross-check of flexarm.modes (through flexarm.inversion.rack).

Nondimensional: xi = r/l, beta = (rho A omega^2 l^4 / EI)^(1/4), mu = M_p/(rho A l),
j = J_p/(rho A l^3). Tip conditions (derivatives in xi):
    phi''(1) = j beta^4 phi'(1)        (bending moment = payload rotary inertia)
    phi'''(1) = -mu beta^4 phi(1)      (shear = payload mass)
Bounded basis e^{-beta xi}, e^{beta (xi - 1)}, cos beta xi, sin beta xi keeps every entry O(1).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from flexarm.inversion.rack import QuadratureMatrices, gauss


def _basis(beta, xi, k):
    """k-th xi-derivative of the four bounded basis functions, divided by beta^k; shape (..., 4)."""
    xi = np.asarray(xi, dtype=float)[..., None]
    e1 = (-1.0) ** k * np.exp(-beta * xi)
    e2 = np.exp(beta * (xi - 1.0))
    ph = beta * xi + k * np.pi / 2
    return np.concatenate([e1, e2, np.cos(ph), np.sin(ph)], axis=-1)


def boundary_matrix(beta, mu, j):
    """Rows: phi(0), phi'(0), tip moment, tip shear (each scaled to O(1))."""
    b4 = beta**4
    return np.stack([
        _basis(beta, 0.0, 0),
        _basis(beta, 0.0, 1),
        _basis(beta, 1.0, 2) - j * beta**3 * _basis(beta, 1.0, 1),
        _basis(beta, 1.0, 3) + mu * beta * _basis(beta, 1.0, 0),
    ])


def frequency_function(beta, mu, j):
    return np.linalg.det(boundary_matrix(beta, mu, j))


def betas(n, mu, j, step=0.02):
    """First n roots beta_i of the frequency equation."""
    out, b = [], 0.3
    f0 = frequency_function(b, mu, j)
    while len(out) < n:
        b1 = b + step
        f1 = frequency_function(b1, mu, j)
        if np.sign(f1) != np.sign(f0):
            out.append(brentq(frequency_function, b, b1, args=(mu, j), xtol=1e-14))
        b, f0 = b1, f1
    return np.array(out)


def shape_coefficients(beta, mu, j):
    """Null vector of the boundary matrix: the mode's coefficients in the bounded basis."""
    _, _, vt = np.linalg.svd(boundary_matrix(beta, mu, j))
    return vt[-1]


def shape(beta, coef, xi, k=0):
    """k-th xi-derivative of the mode at xi (not divided by beta^k)."""
    return _basis(beta, xi, k) @ coef * beta**k


class Modes(QuadratureMatrices):
    """First n modes, normalised to modal mass rho A l and phi(1) > 0 (or phi'(1) when phi(1) = 0)."""

    def __init__(self, n, mu, j, quad=240):
        self.mu, self.j = mu, j
        self.beta = betas(n, mu, j)
        self._xg, self._wg = gauss(quad)
        coefs = []
        for b in self.beta:
            c = shape_coefficients(b, mu, j)
            phi = shape(b, c, self._xg)
            m = self._wg @ phi**2 + mu * shape(b, c, 1.0) ** 2 + j * shape(b, c, 1.0, 1) ** 2
            c = c / np.sqrt(m)
            tip = shape(b, c, 1.0)
            c = c * (np.sign(tip) if abs(tip) > 1e-9 else np.sign(shape(b, c, 1.0, 1)))
            coefs.append(c)
        self.coef = np.array(coefs)

    def phi(self, xi, k=0):
        """phi_i^(k)(xi) in xi-derivatives; shape (..., n)."""
        return np.stack([shape(b, c, xi, k) for b, c in zip(self.beta, self.coef)], axis=-1)
