"""Private stand-in for flexarm.modes: exact clamped-free modes with tip mass and inertia.

Nondimensional: xi = r/l, beta = (rho A omega^2 l^4 / EI)^(1/4), mu = M_p/(rho A l),
j = J_p/(rho A l^3). Tip conditions (derivatives in xi):
    phi''(1) = j beta^4 phi'(1)        (bending moment = payload rotary inertia)
    phi'''(1) = -mu beta^4 phi(1)      (shear = payload mass)
Bounded basis e^{-beta xi}, e^{beta (xi - 1)}, cos beta xi, sin beta xi keeps every entry O(1).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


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


_GAUSS = {}


def gauss(n=240):
    """Gauss-Legendre nodes and weights on [0, 1] (cached: computing them costs an eigensolve)."""
    if n not in _GAUSS:
        x, w = np.polynomial.legendre.leggauss(n)
        _GAUSS[n] = (0.5 * (x + 1), 0.5 * w)
    return _GAUSS[n]


class QuadratureMatrices:
    """Modal integrals by Gauss quadrature over the beam, for any class with `phi(xi, k)`,
    `mu`, `j` and the nodes `_xg`, `_wg`."""

    def integral(self):
        """int_0^1 phi_i d xi."""
        return self._wg @ self.phi(self._xg)

    def beam_mass_matrix(self):
        """int phi_i phi_j over the beam alone (the payload left out)."""
        P = self.phi(self._xg)
        return (P.T * self._wg) @ P

    def mass_matrix(self):
        """int phi_i phi_j + mu phi_i(1) phi_j(1) + j phi_i'(1) phi_j'(1) (identity for exact modes)."""
        P, t, d = self.phi(self._xg), self.phi(1.0), self.phi(1.0, 1)
        return (P.T * self._wg) @ P + self.mu * np.outer(t, t) + self.j * np.outer(d, d)

    def stiffness_matrix(self):
        """int phi_i'' phi_j'' (diag(beta^4) for exact modes)."""
        P2 = self.phi(self._xg, 2)
        return (P2.T * self._wg) @ P2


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
