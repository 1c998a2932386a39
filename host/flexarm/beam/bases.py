"""Bases of the beam equation w'''' = beta^4 w: derivative tables d[..., k, i] = k-th derivative
of basis function i at a point.

Basis. Sasaki & Inooka's cos/sin/cosh/sinh basis overflows and, long before that, makes the matrix
singular in double precision. The default "bounded" basis is w = sum_i c_i exp(lam_i (x - rho_i))
with lam_i = beta {1, -1, i, -i} and rho_i = 1 where Re lam_i > 0, else 0: every entry is O(1).
For |beta| < 1, where the exponentials become nearly dependent, the Krylov (Duncan) functions
f_j(x) = sum_m beta^(4m) x^(4m+j) / (4m+j)!, j = 0..3, are used instead (entire in beta^4, exact
at s = 0). All bases give the same physical answer; tests compare them.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ROOTS", "basis_derivs", "exp_derivs", "fourth_root", "solve_rows"]

# Fourth roots of unity: the four exponents lam_i = beta * ROOTS.
ROOTS = np.array([1.0, -1.0, 1.0j, -1.0j])
_KRYLOV_BELOW = 1.0  # |beta| below which the Krylov series basis is used
_KRYLOV_TERMS = 14  # series terms; |beta| < 1 gives a truncation error < 1e-60


def fourth_root(b4):
    """A fourth root of beta^4 (which one does not matter: the exponent set is the same)."""
    return np.sqrt(np.sqrt(b4))


def exp_derivs(lam, rho, x):
    """Bounded exponential basis exp(lam (x - rho)) and its first three derivatives."""
    out = np.empty(lam.shape[:-1] + (4, 4), dtype=complex)
    out[..., 0, :] = np.exp(lam * (x - rho))
    for k in range(1, 4):
        out[..., k, :] = out[..., k - 1, :] * lam
    return out


def _krylov_derivs(b4, x: float):
    """Krylov functions f_j(x) = sum_m b^m x^(4m+j)/(4m+j)! and derivatives (f_j' = f_(j-1),
    f_0' = b f_3): exact and well conditioned for small |beta|, including s = 0."""
    b4 = np.asarray(b4, dtype=complex)
    f = []
    for j in range(4):
        term = np.full(b4.shape, x**j / math.factorial(j), dtype=complex)
        total = np.zeros(b4.shape, dtype=complex)
        for m in range(_KRYLOV_TERMS):
            total = total + term
            n = 4 * m + j
            term = term * b4 * x**4 / ((n + 1) * (n + 2) * (n + 3) * (n + 4))
        f.append(total)
    rows = [[f[j - k] if j >= k else b4 * f[j - k + 4] for j in range(4)] for k in range(4)]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _trig_derivs(beta, x):
    """Sasaki & Inooka's basis cos, sin, cosh, sinh of beta x (eq. 16) and derivatives; overflows and
    loses conditioning for large |beta| (kept to cross-check the bounded basis)."""
    bx = beta * x
    c, s_, ch, sh = np.cos(bx), np.sin(bx), np.cosh(bx), np.sinh(bx)
    b = beta
    rows = [
        [c, s_, ch, sh],
        [-b * s_, b * c, b * sh, b * ch],
        [-(b**2) * c, -(b**2) * s_, b**2 * ch, b**2 * sh],
        [b**3 * s_, -(b**3) * c, b**3 * sh, b**3 * ch],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def basis_derivs(b4, x, basis: str):
    """Derivative tables at x = 0, x = 1 and at each of the points `x` (shape (..., 4, n, 4))."""
    b4 = np.asarray(b4, dtype=complex)
    beta = fourth_root(b4)
    shape = b4.shape
    d0 = np.empty(shape + (4, 4), dtype=complex)
    d1 = np.empty(shape + (4, 4), dtype=complex)
    dx = np.empty(shape + (4, x.size, 4), dtype=complex)
    if basis == "auto":
        small = np.abs(beta) < _KRYLOV_BELOW
        groups = [("krylov", small), ("bounded", ~small)]
    elif basis in ("krylov", "bounded", "trig"):
        groups = [(basis, np.ones(shape, dtype=bool))]
    else:
        raise ValueError(f"unknown basis {basis!r}")
    for kind, mask in groups:
        if not mask.any():
            continue
        if mask.all():  # one basis for every node: no masked copies
            return _one_basis(kind, b4, beta, x)
        bm, qm = b4[mask], beta[mask]
        if kind == "krylov":
            d0[mask] = _krylov_derivs(bm, 0.0)
            d1[mask] = _krylov_derivs(bm, 1.0)
            if x.size:
                dx[mask] = np.stack([_krylov_derivs(bm, xi) for xi in x], axis=-2)
        elif kind == "bounded":
            lam = qm[..., None] * ROOTS
            rho = (lam.real > 0).astype(float)
            d0[mask] = exp_derivs(lam, rho, 0.0)
            d1[mask] = exp_derivs(lam, rho, 1.0)
            if x.size:
                dx[mask] = np.stack([exp_derivs(lam, rho, xi) for xi in x], axis=-2)
        else:
            d0[mask] = _trig_derivs(qm, 0.0)
            d1[mask] = _trig_derivs(qm, 1.0)
            if x.size:
                dx[mask] = np.stack([_trig_derivs(qm, xi) for xi in x], axis=-2)
    return d0, d1, dx


def _one_basis(kind, b4, beta, x):
    if kind == "krylov":
        tables = [_krylov_derivs(b4, xi) for xi in (0.0, 1.0, *x)]
    elif kind == "bounded":
        lam = beta[..., None] * ROOTS
        rho = (lam.real > 0).astype(float)
        tables = [exp_derivs(lam, rho, xi) for xi in (0.0, 1.0, *x)]
    else:
        tables = [_trig_derivs(beta, xi) for xi in (0.0, 1.0, *x)]
    dx = np.stack(tables[2:], axis=-2) if x.size else np.empty(b4.shape + (4, 0, 4), dtype=complex)
    return tables[0], tables[1], dx


def solve_rows(A, rhs):
    """Batched solve with row equilibration (rows mix alpha^2 and beta^3 scales)."""
    scale = np.max(np.abs(A), axis=-1, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.solve(A / scale, rhs / scale)
