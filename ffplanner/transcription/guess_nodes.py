"""The node solves of the rigid guess (:mod:`ffplanner.transcription.guess`): the stacked
residual of a node (outputs, loop closures, statics of the elastic joints), damped
Newton at one node, and the same solutions for all nodes at once — a sweep that follows
the inverse-kinematics branch from node to node, then Newton steps on one evaluation of
all nodes (:func:`solve_all_nodes`)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: relative singular value below which the output Jacobian counts as rank-deficient
#: (after a failed Newton solve; a solved node must be below SINGULAR_SOLVED)
SINGULAR_FAILED = 1e-8
SINGULAR_SOLVED = 1e-11


def stacked(
    system, q: np.ndarray, y_target: np.ndarray, statics: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Residual ``[y(q) − y_target; Φ(q); statics]`` and its Jacobian (rows, nv).

    ``statics`` are the tangent indices of elastic passive coordinates: their rows are
    ``(g(q) + K (q − q_rest))_p / K_p`` [rad or m], the static deflection error. With
    statics rows, one node evaluation of the system gives the outputs, their Jacobian,
    ``τ(q, 0, 0)`` and its ``q``-derivative together.
    """
    if statics is not None and len(statics):
        nv, ny = system.nv, system.ny
        zero = np.zeros(nv)
        tau, dq = np.empty(nv), np.empty((nv, nv))
        y, J = np.empty(ny), np.empty((ny, nv))
        system.evaluate_node(
            q, zero, zero, np.zeros(system.nu), tau, dq, np.empty((nv, nv)), np.empty((nv, nv)), y, J
        )
    else:
        y, J = system.output_and_jacobian(q)
    res, jac = [y - y_target], [J]
    if system.nlam:
        phi, B = system.closure(q)
        res.append(phi)
        jac.append(B)
    if statics is not None and len(statics):
        k = system.K[statics]
        res.append(tau[statics] / k)
        jac.append(dq[statics] / k[:, None])
    if len(res) == 1:
        return res[0], J
    return np.concatenate(res), np.vstack(jac)


def solve_ik(
    system,
    q0: np.ndarray,
    y_target: np.ndarray,
    cols: np.ndarray,
    iters: int = 100,
    tol: float = 1e-13,
    statics: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Newton on :func:`stacked` from ``q0`` over the tangent columns ``cols``:
    the solution, its residual and the Jacobian there (the last evaluation)."""
    q = q0.copy()
    res, J = stacked(system, q, y_target, statics)
    for _ in range(iters):
        err = -res
        if np.max(np.abs(err)) < tol:
            break
        Ja = J[:, cols]
        lam = 1e-10 + 1e-3 * float(err @ err)
        if Ja.shape[0] <= Ja.shape[1]:
            dq_a = Ja.T @ np.linalg.solve(Ja @ Ja.T + lam * np.eye(len(err)), err)
        else:  # more equations than unknowns: damped least squares
            dq_a = np.linalg.solve(Ja.T @ Ja + lam * np.eye(Ja.shape[1]), Ja.T @ err)
        step = np.zeros(system.nv)
        step[cols] = dq_a
        nrm = np.linalg.norm(step)
        if nrm > 0.5:
            step *= 0.5 / nrm
        q = pin.integrate(system.model, q, step)
        res, J = stacked(system, q, y_target, statics)
    return q, res, J


def guess_columns(system) -> np.ndarray:
    """Tangent coordinates the rigid guess solves for: the actuated ones, plus — on
    closed loops — the passive joints without a spring (they must move to keep the loop
    closed); elastic passive joints stay at rest."""
    cols = list(system.actuated_v)
    if system.nlam:
        for p, iv in zip(system.passive, system.passive_v, strict=True):
            if p.stiffness == 0.0:
                cols.append(int(iv))
    return np.array(sorted(cols), dtype=int)


def static_coordinates(system) -> np.ndarray:
    """Tangent indices of the elastic passive coordinates whose statics the guess
    solves: passive joints with a spring, on open chains (on closed loops the closure
    multipliers enter their statics; there they stay at rest)."""
    if system.nlam:
        return np.zeros(0, dtype=int)
    out: list[int] = []
    for p in system.passive:
        if p.stiffness > 0.0:
            jm = system.model.joints[system.model.getJointId(p.name)]
            out += range(jm.idx_v, jm.idx_v + jm.nv)
    return np.array(out, dtype=int)


# the all-nodes solve: Newton steps per node in the sweep until a step is this small
# (the stacked polish takes the rest), at most this many, the first with the Jacobian
# of a node at most this many nodes back (a chord step: only the residual is
# evaluated; a predictor error is then cut by the Jacobian's change over those nodes,
# the polish's Newton steps do the rest); polish steps at most; a
# correction this large from the extrapolated start (tangent norm) is left to the
# node-by-node solve, whose predictor is the reference for following the branch
_SWEEP_STEP = 1e-3
_SWEEP_STEPS = 5
_CHORD_NODES = 8
_POLISH_STEPS = 8
_MAX_CORRECTION = 0.25


def solve_all_nodes(nlp, q: np.ndarray, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray] | None:
    """The configurations the node-by-node solve of
    :func:`~ffplanner.transcription.guess.rigid_guess` finds, with the node loop's work
    moved out of it: a sweep takes each node near its solution by Newton steps from an extrapolation of
    the previous nodes (following the branch from the seed as that predictor does), then
    all nodes are polished together to the same tolerance by Newton steps on one
    evaluation of all nodes each. Returns the configurations and the stacked Jacobians
    there (N, rows, nv), or ``None`` — then the node-by-node solve runs, which also
    names any failure — for a model other than the plain one (no batched node
    evaluation, Lie-group coordinates, loop closures, more unknowns than rows: the
    solution would then depend on the path of the iterates), a large or capped step,
    no convergence or a near-singular output.

    Args:
        q: the start of the first node's Newton solve (the seeded rest configuration).
    """
    system = nlp.system
    N, nv, ny = nlp.N, system.nv, system.ny
    kin_cols, statics = guess_columns(system), static_coordinates(system)
    cols = np.union1d(kin_cols, statics).astype(int)
    plain = system.batched_evaluation and system.is_euclidean and not system.nlam
    if not plain or ny + len(statics) != len(cols) or N < 2:
        return None
    t, Yd = nlp.t, nlp.y_des
    Q = np.empty((N, nv))
    Q[0], res, _ = solve_ik(system, q, Yd[0], cols, statics=statics)
    if np.max(np.abs(res)) > 1e-8:
        return None
    try:
        inv, fresh = None, 0  # the sweep's Jacobian inverse and the node it is from
        W = _extrapolation_weights(t)
        for k in range(1, N):
            q0 = q = W[k] @ Q[k - 3 : k] if k > 2 else _extrapolate(t, Q, k)
            for i in range(_SWEEP_STEPS):
                if inv is None or i or k - fresh >= _CHORD_NODES:
                    res, J = stacked(system, q, Yd[k], statics)
                    inv, fresh = np.linalg.inv(J[:, cols]), k
                else:  # a chord step: the Jacobian of a node a few steps back
                    res = _residual(system, q, Yd[k], statics)
                step = inv @ -res
                q = q.copy()
                q[cols] += step
                if abs(step).max() <= _SWEEP_STEP:
                    break
            else:
                return None
            d = q - q0
            if d @ d > _MAX_CORRECTION**2:
                return None
            Q[k] = q
        swept = Q.copy()
        polished = _polish(system, Q, Yd, cols, statics, tol)
    except np.linalg.LinAlgError:
        return None
    if polished is None or np.max(np.linalg.norm(Q - swept, axis=1)) > _MAX_CORRECTION:
        return None
    Jk = polished[:, :ny][:, :, kin_cols]
    if Jk.size and Jk.shape[1] <= Jk.shape[2]:  # the rank test of singular_output
        sv = np.linalg.svd(Jk, compute_uv=False)
        if np.any(sv[:, -1] <= SINGULAR_SOLVED * np.maximum(sv[:, 0], 1.0)):
            return None
    return Q, polished


def _residual(system, q: np.ndarray, y_target: np.ndarray, statics: np.ndarray) -> np.ndarray:
    """The residual of :func:`stacked` alone (no derivatives: the sweep's chord steps)."""
    res = system.output(q) - y_target
    if not len(statics):
        return res
    zero = np.zeros(system.nv)
    return np.concatenate([res, system.inverse_dynamics(q, zero, zero)[statics] / system.K[statics]])


def _polish(system, Q: np.ndarray, Yd: np.ndarray, cols, statics, tol: float) -> np.ndarray | None:
    """Newton steps on every node whose residual is not under ``tol`` (``Q`` updated in
    place), all nodes evaluated at once; the stacked Jacobians at the solution, or
    ``None`` when a step is capped or the steps do not converge."""
    N, nv = Q.shape
    R, Y = np.empty((N, nv)), np.empty((N, system.ny))
    DQ, DV, M = np.empty((N, nv, nv)), np.empty((N, nv, nv)), np.empty((N, nv, nv))
    JY = np.empty((N, system.ny, nv))
    zero, k_st = np.zeros((N, nv)), system.K[statics]
    for _ in range(_POLISH_STEPS + 1):
        system.evaluate_nodes(Q, zero, zero, np.zeros((N, system.nu)), R, DQ, DV, M, Y, JY)
        res = np.concatenate([Y - Yd, R[:, statics] / k_st], axis=1)
        J = np.concatenate([JY, DQ[:, statics] / k_st[:, None]], axis=1)
        todo = np.flatnonzero(np.max(np.abs(res), axis=1) >= tol)
        if not len(todo):
            return J
        step = np.linalg.solve(J[todo][:, :, cols], -res[todo][:, :, None])[:, :, 0]
        if np.max(np.linalg.norm(step, axis=1)) > 0.5:
            return None
        Q[np.ix_(todo, cols)] += step
    return None


def _extrapolate(t: np.ndarray, Q: np.ndarray, k: int) -> np.ndarray:
    """The start for node ``k`` of the first three: the first node's configuration, then
    the line through the first two (later nodes: :func:`_extrapolation_weights`, the
    parabola through the last three)."""
    if k == 1:
        return Q[0].copy()
    return Q[1] + (Q[1] - Q[0]) * ((t[2] - t[1]) / (t[1] - t[0]))


def _extrapolation_weights(t: np.ndarray) -> np.ndarray:
    """The weights of :func:`_extrapolate` on nodes ``k − 3, k − 2, k − 1`` for every
    ``k ≥ 3`` (rows 0–2 unused), shape (N, 3)."""
    W = np.zeros((len(t), 3))
    t0, t1, t2, tk = t[:-3], t[1:-2], t[2:-1], t[3:]
    W[3:, 0] = (tk - t1) * (tk - t2) / ((t0 - t1) * (t0 - t2))
    W[3:, 1] = (tk - t0) * (tk - t2) / ((t1 - t0) * (t1 - t2))
    W[3:, 2] = (tk - t0) * (tk - t1) / ((t2 - t0) * (t2 - t1))
    return W


def node_rates(system, nlp, Q: np.ndarray, J: np.ndarray, cols) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Q, V, QDD)`` from the solved configurations and their Jacobians, as the
    node-by-node solve of :func:`~ffplanner.transcription.guess.rigid_guess` computes
    them node by node (no closures here)."""
    N, nv, ny = nlp.N, system.nv, system.ny
    Jc = J[:, :, cols]
    P = np.empty((N, len(cols), Jc.shape[1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        sv = np.linalg.svd(Jc, compute_uv=False)
        good = sv[:, 0] / sv[:, -1] < 1e10 if Jc.shape[1] == Jc.shape[2] else np.zeros(N, bool)
    P[good] = np.linalg.inv(Jc[good])
    P[~good] = np.linalg.pinv(Jc[~good])
    rows = np.zeros((N, Jc.shape[1]))
    V, QDD = np.zeros((N, nv)), np.zeros((N, nv))
    rows[:, :ny] = nlp.yd_des
    V[:, cols] = np.einsum("kij,kj->ki", P, rows)
    # the statics rows' own drift (d/dt of their Jacobian) is left out: a guess
    rows[:, :ny] = nlp.ydd_des - np.array([system.frame_velocity_drift(Q[k], V[k]) for k in range(N)])
    QDD[:, cols] = np.einsum("kij,kj->ki", P, rows)
    return Q, V, QDD
