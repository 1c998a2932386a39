"""Sec. 3: the correction problem, e = ^B w_d - ^B w(q), V = e^T P e / 2 (eq. 14), and its solvers:
Gauss-Newton (batched and for one problem, with the nearest-solution phase) and the paper's
steepest descent."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm import Arm
from .recursion import Statics, wrench_recursion_batch
from .scalar import _recursion_one, wrench_recursion

ONE_DEGREE = math.radians(1.0)  # rad: the paper's limit on a joint's step

__all__ = [
    "StuckError",
    "weighting_P",
    "lyapunov_V",
    "OK",
    "STUCK_NULL",
    "STUCK_DESCENT",
    "NOT_CONVERGED",
    "STATUS_TEXT",
    "Correction",
    "family_dimension",
    "solve_default_batch",
    "solve_default_one",
    "solve_default",
    "solve_bicchi",
    "correct",
]


class StuckError(RuntimeError):
    """The solver stopped without a solution: P e in Null(G^T) with e != 0, or no progress."""

    def __init__(self, message: str, q: np.ndarray, V: float, iterations: int):
        super().__init__(message)
        self.q = q
        self.V = V
        self.iterations = iterations


def weighting_P(force_scale: float, moment_scale: float) -> np.ndarray:
    """P = diag(1/F^2 (x3), 1/M^2 (x3)): makes V dimensionless. Bicchi & Melchiorri's "identity with proper
    units" is force_scale = 1 N, moment_scale = 1 N m."""
    return np.diag([force_scale**-2] * 3 + [moment_scale**-2] * 3)


def lyapunov_V(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """V = e^T P e / 2, the Lyapunov function of eq. 14 (works on stacks of e)."""
    return 0.5 * np.einsum("...i,ij,...j->...", e, P, e)


OK, STUCK_NULL, STUCK_DESCENT, NOT_CONVERGED = 0, 1, 2, 3
STATUS_TEXT = {
    OK: "converged",
    STUCK_NULL: "stuck: P e in Null(G^T) with e != 0 (the wrench error cannot be reduced)",
    STUCK_DESCENT: "stuck: no step lowers V (a minimum with e != 0, P e in Null(G^T))",
    NOT_CONVERGED: "not converged within the iteration limit (the task may be out of reach of this arm)",
}


@dataclass
class Correction:
    """Result of one set-point correction (SI: rad or m, N, N m)."""

    method: str
    q_initial: np.ndarray
    q_final: np.ndarray
    initial: Statics
    final: Statics
    e_initial: np.ndarray
    e_final: np.ndarray
    V_initial: float
    V_final: float
    iterations: int
    family_dimension: int  # n - rank(G) at the solution: set-points the task leaves free
    choice: str  # which member of the solution family the solver returned


def _joint_scale(arm: Arm, length_scale: float) -> np.ndarray:
    """Joint-space unit of a step: 1 rad for revolute, `length_scale` m for prismatic joints."""
    return np.where(arm.revolute, 1.0, length_scale)


def _null_gradient(G, P, E, tol=1e-12):
    """P e in Null(G^T): |G^T P e| <= tol |G| |P e| (one problem or stacks)."""
    Pe = E @ P
    g = np.einsum("...ij,...i->...j", G, Pe)
    return np.linalg.norm(g, axis=-1) <= tol * np.linalg.norm(G, axis=(-2, -1)) * np.linalg.norm(Pe, axis=-1)


def family_dimension(arm: Arm, G: np.ndarray, P: np.ndarray, length_scale: float = 1.0) -> int:
    """n - rank of the weighted G: how many set-point combinations the task leaves free."""
    A = np.sqrt(np.diag(P))[:, None] * G * _joint_scale(arm, length_scale)[None, :]
    s = np.linalg.svd(A, compute_uv=False)
    return arm.n - (int(np.sum(s > s[0] * 1e-9)) if s[0] > 0 else 0)


def _choice_text(secondary: str, length_scale: float) -> str:
    if secondary == "nearest":
        return (
            "the solution nearest to the encoder set-points in joint space (|q - q_enc| in rad, "
            f"prismatic joints in units of {length_scale:g} m)"
        )
    return (
        "where minimum-norm Gauss-Newton steps from the encoder set-points end (each step is "
        "the smallest change that cancels the linearised error; not the nearest solution)"
    )


def solve_default_batch(
    arm: Arm,
    Q0,
    W_E,
    W_d,
    P,
    *,
    tolerance=1e-12,
    max_iterations=20,
    length_scale=1.0,
    secondary="none",
    Q_ref=None,
    q_tolerance=1e-10,
    max_step=0.5,
):
    """Gauss-Newton on V for a stack of B problems with the analytic G.

    A step solves P^(1/2) G dq = P^(1/2) e in least squares with the smallest |dq| (joint units:
    rad, prismatic joints in `length_scale` m), so redundant arms and planar tasks (rank G < 6)
    are handled; a step is shortened to at most `max_step` (rad, or length_scale units) per joint,
    and steps that do not lower V are halved. With secondary = "none" the answer is where these
    steps from Q0 end (quadratic convergence where G keeps its rank, linear near a workspace
    boundary such as the paper's stretched arms). With secondary = "nearest" the answer is the
    solution nearest to Q_ref (default Q0), found per problem by `solve_default_one` (its second
    phase, `_nearest_one`, is not batched). Iterations count both phases.
    Returns (Q, E, V, G, iterations, status); status OK, STUCK_NULL, STUCK_DESCENT or
    NOT_CONVERGED per problem.
    """
    Q = np.array(np.atleast_2d(Q0), dtype=float)
    B = Q.shape[0]
    W_E = np.broadcast_to(np.asarray(W_E, dtype=float), (B, 6))
    W_d = np.broadcast_to(np.asarray(W_d, dtype=float), (B, 6))
    if secondary == "nearest":
        Q_ref = Q if Q_ref is None else np.broadcast_to(np.asarray(Q_ref, dtype=float), Q.shape)
        runs = [
            solve_default_one(
                arm,
                Q[b],
                W_E[b],
                W_d[b],
                P,
                tolerance=tolerance,
                max_iterations=max_iterations,
                length_scale=length_scale,
                secondary=secondary,
                q_ref=Q_ref[b],
                q_tolerance=q_tolerance,
                max_step=max_step,
            )
            for b in range(B)
        ]
        Q, E, V, G, iterations, status = (np.array(x) for x in zip(*runs))
        return Q, E, V, G, iterations, status
    scale = _joint_scale(arm, length_scale)
    sp = np.sqrt(np.diag(P))
    st = wrench_recursion_batch(arm, Q, W_E, jacobian=True)
    E = W_d - st.wrench[:, 0]
    V = lyapunov_V(E, P)
    assert st.G is not None
    G = st.G
    iterations = np.zeros(B, dtype=int)
    status = np.full(B, OK)
    done = np.zeros(B, dtype=bool)
    for k in range(max_iterations + 1):
        act = np.nonzero(~done & (status == OK))[0]
        fin = V[act] < tolerance
        done[act[fin]] = True
        act = act[~fin]
        if act.size == 0:
            break
        if k == max_iterations:
            status[act] = NOT_CONVERGED
            break
        null = _null_gradient(G[act], P, E[act])
        status[act[null]] = STUCK_NULL
        act = act[~null]
        if act.size == 0:
            break
        Uu, s, Vt = np.linalg.svd(sp[:, None] * G[act] * scale, full_matrices=False)
        keep = s > s[:, :1] * 1e-9
        coef = np.where(keep, np.einsum("bik,bi->bk", Uu, sp * E[act]) / np.where(keep, s, 1.0), 0.0)
        dx = np.einsum("bkj,bk->bj", Vt, coef)
        big = np.abs(dx).max(axis=-1, initial=0.0)
        dx *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        step = np.ones(act.size)
        todo = np.arange(act.size)
        while todo.size:
            idx = act[todo]
            Qn = Q[idx] + (step[todo, None] * dx[todo]) * scale
            stn = wrench_recursion_batch(arm, Qn, W_E[idx], jacobian=True)
            En = W_d[idx] - stn.wrench[:, 0]
            Vn = lyapunov_V(En, P)
            assert stn.G is not None
            ok = (Vn < V[idx]) | (Vn < tolerance)
            good = idx[ok]
            Q[good], E[good], V[good], G[good] = Qn[ok], En[ok], Vn[ok], stn.G[ok]
            iterations[good] += 1
            todo = todo[~ok]
            step[todo] *= 0.5
            dead = step[todo] < 1e-8
            status[act[todo[dead]]] = STUCK_DESCENT
            todo = todo[~dead]
    return Q, E, V, G, iterations, status


def solve_default_one(
    arm: Arm,
    q0,
    w_E,
    w_d,
    P,
    *,
    tolerance=1e-12,
    max_iterations=20,
    length_scale=1.0,
    secondary="none",
    q_ref=None,
    q_tolerance=1e-10,
    max_step=0.5,
):
    """solve_default_batch for one problem (same steps, stopping rule and stuck detection), on the
    scalar recursion _recursion_one; with secondary = "nearest", `_nearest_one` follows from the
    solution found. Returns (q, e, V, G, iterations, status) without the batch axis.
    """
    q = np.array(q0, dtype=float)
    w_d = np.asarray(w_d, dtype=float)
    scale = _joint_scale(arm, length_scale)
    sp = np.sqrt(np.diag(P))
    wB, G = _recursion_one(arm, q, w_E)
    e = w_d - wB
    V = float(lyapunov_V(e, P))
    iterations, status = 0, OK
    while tolerance <= V:
        if iterations == max_iterations:
            return q, e, V, G, iterations, NOT_CONVERGED
        if _null_gradient(G, P, e):
            return q, e, V, G, iterations, STUCK_NULL
        Uu, s, Vt = np.linalg.svd(sp[:, None] * G * scale, full_matrices=False)
        keep = s > s[0] * 1e-9
        dx = Vt.T @ np.where(keep, (Uu.T @ (sp * e)) / np.where(keep, s, 1.0), 0.0)
        big = float(np.abs(dx).max(initial=0.0))
        dx = dx * min(1.0, max_step / max(big, 1e-300))
        step = 1.0
        while True:
            qn = q + (step * dx) * scale
            wB, Gn = _recursion_one(arm, qn, w_E)
            en = w_d - wB
            Vn = float(lyapunov_V(en, P))
            if Vn < V or Vn < tolerance:
                q, e, V, G = qn, en, Vn, Gn
                iterations += 1
                break
            step *= 0.5
            if step < 1e-8:
                return q, e, V, G, iterations, STUCK_DESCENT
    if secondary != "nearest":
        return q, e, V, G, iterations, status
    q_ref = np.array(q0, dtype=float) if q_ref is None else np.asarray(q_ref, dtype=float)
    return _nearest_one(
        arm,
        q,
        e,
        V,
        G,
        w_E,
        w_d,
        P,
        q_ref,
        scale,
        tolerance=tolerance,
        q_tolerance=q_tolerance,
        max_step=max_step,
        iterations=iterations,
        max_iterations=max_iterations,
    )


def _nearest_one(
    arm: Arm,
    q,
    e,
    V,
    G,
    w_E,
    w_d,
    P,
    q_ref,
    scale,
    *,
    tolerance,
    q_tolerance,
    max_step,
    iterations,
    max_iterations,
    h=1e-7,
):
    """Second phase of secondary = "nearest": from a solution, SQP steps to the solution nearest
    q_ref, min |x - x_ref|^2 / 2 subject to c(x) = P^(1/2) e = 0 (x = q / scale).

    Each step is Newton's step on the KKT conditions in the rank-k range of A = dc/dx = U S V^T:
    a Gauss-Newton restoration p_y = -S^-1 U^T c along the range basis Y, and in the null-space
    basis Z the minimiser of the quadratic model with the Lagrangian's Hessian
    H = I + d(A^T mu)/dx (multipliers from x - x_ref + A^T mu = 0; the derivative by forward
    differences of G, n more recursions per step). Z^T H Z is used with its eigenvalues replaced
    by their absolute values (at least 1e-3), so that near a maximum of the distance along the
    solution set the step still goes downhill, at Newton's pace. Stops at V < tolerance with |Z^T (x - x_ref)| <= q_tolerance (first-order
    optimality), NOT_CONVERGED after max_iterations steps of both phases. Quadratic convergence
    near a regular minimum. The earlier first-order version (null-space moves, then Gauss-Newton
    restoration) converged linearly and from set-points away from 0 mostly not at all on the
    paper's stretched-arm examples (docs/statics.md#solvers).
    """
    sp = np.sqrt(np.diag(P))
    n = arm.n
    while True:
        A = -(sp[:, None] * G * scale)
        U, s, Vt = np.linalg.svd(A)
        k = int(np.sum(s > s[0] * 1e-9))
        Y, Z, Uk, Sk = Vt[:k].T, Vt[k:].T, U[:, :k], s[:k]
        d = (q - q_ref) / scale
        if tolerance > V and np.linalg.norm(Z.T @ d) <= q_tolerance:
            return q, e, V, G, iterations, OK
        if iterations == max_iterations:
            return q, e, V, G, iterations, NOT_CONVERGED
        mu = -Uk @ ((Y.T @ d) / Sk)
        base = A.T @ mu
        D = np.empty((n, n))
        for j in range(n):
            qj = q.copy()
            qj[j] += h * scale[j]
            Gj = _recursion_one(arm, qj, w_E)[1]
            D[:, j] = (-(sp[:, None] * Gj * scale).T @ mu - base) / h
        H = np.eye(n) + 0.5 * (D + D.T)
        py = -(Uk.T @ (sp * e)) / Sk
        lam, Q = np.linalg.eigh(Z.T @ H @ Z)
        lam = np.maximum(np.abs(lam), 1e-3)
        pz = -Q @ ((Q.T @ (Z.T @ (d + H @ (Y @ py)))) / lam)
        dx = Y @ py + Z @ pz
        dx = dx * min(1.0, max_step / max(float(np.abs(dx).max(initial=0.0)), 1e-300))
        q = q + dx * scale
        wB, G = _recursion_one(arm, q, w_E)
        e = w_d - wB
        V = float(lyapunov_V(e, P))
        iterations += 1


def solve_default(
    arm: Arm, q0, w_E, w_d, P, *, tolerance=1e-12, max_iterations=20, length_scale=1.0, secondary="none", q_ref=None
) -> Correction:
    """The default solver (Gauss-Newton, see solve_default_batch) for one problem.

    Raises StuckError instead of returning a point that is not a solution.
    """
    q0 = np.asarray(q0, dtype=float)
    q, _e, V, _G, it, status = solve_default_one(
        arm,
        q0,
        w_E,
        w_d,
        P,
        tolerance=tolerance,
        max_iterations=max_iterations,
        length_scale=length_scale,
        secondary=secondary,
        q_ref=q_ref,
    )
    if status != OK:
        raise StuckError(f"default method {STATUS_TEXT[status]}; V = {V:.3g} after {it} iterations", q, V, it)
    return _finish("default", arm, q0, q, w_E, w_d, P, it, length_scale, _choice_text(secondary, length_scale))


def solve_bicchi(
    arm: Arm, q0, w_E, w_d, P, *, tolerance=1e-6, max_iterations=100000, max_step=ONE_DEGREE, length_scale=1.0
) -> Correction:
    """Bicchi & Melchiorri's discrete algorithm: q_{n+1} = q_n + T lambda_n S_n G_n^T P e_n.

    T lambda_n = (g^T S g) / ((G S g)^T P (G S g)), g = G^T P e, is the exact minimiser of the
    linearised V along S_n g (Das, Slotine & Sheridan). S_n = sigma_n I (joint units as in
    solve_default) with sigma_n <= 1 chosen so that no joint moves more than `max_step` rad
    (prismatic: max_step * length_scale m) in one iteration. Stops at V < tolerance; raises
    StuckError when q' = 0 with e != 0 (P e in Null(G^T)), when V stops decreasing (relative
    decrease below 1e-9 per step: a minimum with e != 0), or after `max_iterations`.
    """
    q0 = np.asarray(q0, dtype=float)
    w_d = np.asarray(w_d, dtype=float)
    scale = _joint_scale(arm, length_scale)
    q = q0.copy()
    V_prev = math.inf
    for it in range(max_iterations + 1):
        st = wrench_recursion(arm, q, w_E, jacobian=True)
        e = w_d - st.wrench[0]
        V = float(lyapunov_V(e, P))
        if tolerance > V:
            return _finish(
                "bicchi",
                arm,
                q0,
                q,
                w_E,
                w_d,
                P,
                it,
                length_scale,
                "where Bicchi & Melchiorri's steepest descent from the encoder set-points ends",
            )
        if it == max_iterations:
            raise StuckError(f"Bicchi method {STATUS_TEXT[NOT_CONVERGED]}; V = {V:.3g} after {it} iterations", q, V, it)
        assert st.G is not None
        if _null_gradient(st.G[None], P, e[None])[0]:
            raise StuckError(f"Bicchi method {STATUS_TEXT[STUCK_NULL]}; V = {V:.3g}", q, V, it)
        if it > 0 and V_prev - V <= 1e-9 * V_prev:
            raise StuckError(f"Bicchi method {STATUS_TEXT[STUCK_DESCENT]}; V = {V:.3g} after {it} iterations", q, V, it)
        V_prev = V
        g = st.G.T @ (P @ e)
        Sg = g * scale**2
        GSg = st.G @ Sg
        dq = (float(g @ Sg) / float(GSg @ P @ GSg)) * Sg
        big = float(np.max(np.abs(dq) / scale))
        if big > max_step:
            dq *= max_step / big
        q = q + dq
    raise AssertionError("unreachable")


def _finish(method, arm, q0, q, w_E, w_d, P, iterations, length_scale, choice) -> Correction:
    ini = wrench_recursion(arm, q0, w_E, jacobian=True)
    fin = wrench_recursion(arm, q, w_E, jacobian=True)
    e0, e1 = w_d - ini.wrench[0], w_d - fin.wrench[0]
    assert fin.G is not None
    return Correction(
        method=method,
        q_initial=q0,
        q_final=q,
        initial=ini,
        final=fin,
        e_initial=e0,
        e_final=e1,
        V_initial=float(lyapunov_V(e0, P)),
        V_final=float(lyapunov_V(e1, P)),
        iterations=iterations,
        family_dimension=family_dimension(arm, fin.G, P, length_scale),
        choice=choice,
    )


def correct(arm: Arm, q0, w_E, w_d, P, method="default", **kw) -> Correction:
    """Corrected set-points for ^B w_d under ^E w, by `method` ("default" or "bicchi")."""
    if method == "default":
        return solve_default(arm, q0, w_E, w_d, P, **kw)
    if method == "bicchi":
        return solve_bicchi(arm, q0, w_E, w_d, P, **kw)
    raise ValueError(f"unknown method {method!r}")
