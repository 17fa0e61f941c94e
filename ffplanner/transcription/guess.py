"""Initial guess: the machine in quasi-static equilibrium along the path.

At every node the guess solves ``y(q) = y_d(t_k)`` (and the loop closures ``Φ(q) = 0``)
together with the statics of the elastic passive joints, ``K (q_p − q_rest) = −g_p(q)``
(springs against gravity; ``q_p = q_rest`` without gravity), by damped Newton, each
node starting from the previous one so the inverse-kinematics branch is followed
continuously from the seed (on open chains whose rows are as many as the unknowns,
:func:`solve_all_nodes` gets the same solutions with one evaluation of all nodes per
Newton step after a sweep that follows the branch). A start (and end) pose held by the springs against gravity
is so found without a hand-computed ``rest``. Velocities and accelerations come from the
same Jacobian (``J v = ẏ_d``, ``J qdd = ÿ_d − J̇ v``), the pseudo-accelerations from the
generalized-α recursion and ``u`` from the inverse dynamics.

When Newton fails, the output Jacobian is checked for rank loss first
(:class:`~ffplanner.errors.SingularOutputError` names the components and joints), so
an unreachable target (:class:`~ffplanner.errors.UnreachablePathError`, distance in
the output's own unit) means a target out of reach.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from ffplanner.errors import AssemblyError, SingularOutputError, StaticEquilibriumError, UnreachablePathError
from ffplanner.model.closures import velocity_drift

_log = logging.getLogger(__name__)

#: relative singular value below which the output Jacobian counts as rank-deficient
#: (after a failed Newton solve; a solved node must be below SINGULAR_SOLVED)
SINGULAR_FAILED = 1e-8
SINGULAR_SOLVED = 1e-11


def _stacked(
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


def _solve_ik(
    system,
    q0: np.ndarray,
    y_target: np.ndarray,
    cols: np.ndarray,
    iters: int = 100,
    tol: float = 1e-13,
    statics: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Newton on :func:`_stacked` from ``q0`` over the tangent columns ``cols``:
    the solution, its residual and the Jacobian there (the last evaluation)."""
    q = q0.copy()
    res, J = _stacked(system, q, y_target, statics)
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
        res, J = _stacked(system, q, y_target, statics)
    return q, res, J


def _closure_of_row(system, row: int) -> str:
    for c in system.closures:
        if row < c.size:
            return c.name
        row -= c.size
    return "joint constraints"


def check_closures(system, q: np.ndarray) -> None:
    """Raise :class:`AssemblyError` naming the first redundant closure (rank of ``B``)."""
    if not system.closures:
        return
    B = system.closure(q)[1]
    start, rank = 0, 0
    for c in system.closures:
        r = np.linalg.matrix_rank(B[: start + c.size], tol=1e-9)
        if r < rank + c.size:
            raise AssemblyError(
                f"loop closure '{c.name}' is redundant at the initial guess: its {c.size} rows add "
                f"only {r - rank} to the rank of the constraint Jacobian B; remove it or constrain "
                "fewer directions (a planar loop needs 'planar_point', not 'point')",
                c.name,
            )
        rank, start = r, start + c.size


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


def singular_output(
    system,
    q: np.ndarray,
    cols: np.ndarray,
    node: int,
    time: float,
    threshold: float,
    J: np.ndarray | None = None,
) -> SingularOutputError | None:
    """The rank-loss error of ``[J_y; B]`` over the columns ``cols`` at ``q`` when its
    smallest singular value is below ``threshold`` times the largest, else ``None``
    (``J``: the rows ``[J_y; B]`` at ``q`` when already evaluated)."""
    if J is None:
        J = _stacked(system, q, np.zeros(system.ny))[1]
    Jc = J[: system.ny + system.nlam, cols]
    if Jc.shape[0] > Jc.shape[1] or not Jc.size:
        return None
    U, sv, Vt = np.linalg.svd(Jc, full_matrices=False)
    smax, smin = float(sv[0]), float(sv[-1])
    if smin > threshold * max(smax, 1.0):
        return None
    rows = system.output_labels() + [f"closure {_closure_of_row(system, i)}" for i in range(system.nlam)]
    u, v = np.abs(U[:, -1]), np.abs(Vt[-1])
    names = system.coordinate_names
    outs = [rows[i] for i in np.flatnonzero(u > 0.2 * u.max())]
    joints = [f"{names[cols[i]]} ({Vt[-1, i]:+.2f})" for i in np.flatnonzero(v > 0.2 * v.max())]
    return SingularOutputError(node, time, outs, joints, smin, smax)


def _unreachable(system, k: int, t: float, err: np.ndarray, statics: np.ndarray):
    """The error for a node where Newton left ``err``: a closure, a static equilibrium
    or an output target, with the distance in that row's unit."""
    worst = int(np.argmax(np.abs(err)))
    ny, m = system.ny, system.nlam
    if worst >= ny + m:  # a statics row
        iv = int(statics[worst - ny - m])
        return StaticEquilibriumError(system.coordinate_names[iv], k, t, float(abs(err[worst])))
    if worst >= ny:  # a closure row
        name = _closure_of_row(system, worst - ny)
        res = float(np.max(np.abs(err[ny : ny + m])))
        return AssemblyError(
            f"loop closure '{name}' cannot be assembled at node {k} (t = {t:.4f} s): "
            f"the rigid guess leaves a closure residual of {res:.3e} m; check the closure's "
            "frames and the initial-guess seed",
            name,
            k,
            t,
            res,
        )
    o = next(
        o
        for o in system.outputs
        if system.output_slice(o.name).start <= worst < system.output_slice(o.name).stop
    )
    sl = system.output_slice(o.name)
    dist = float(np.linalg.norm(err[sl]))
    return UnreachablePathError(
        o.name, k, t, dist, "rad" if o.kind == "orientation" else "m", o.components[worst - sl.start]
    )


def _warn_effort_only(system, wq: np.ndarray) -> None:
    """Warn when kinematic redundancy (an open chain with more actuators than output
    components) is weighed by control effort alone: the self-motion is then weighed
    only through the torques it changes, and the effort-optimal posture is a far
    reconfiguration (on the redundant Panda, gravity torques halved with joint 6 pushed
    past its range) that the SQP approaches by crawling (docs/any-urdf.md)."""
    if system.nlam or system.nu <= system.ny or np.all(wq[system.actuated_v] > 0):
        return
    _log.warning(
        "redundant actuation: %d actuators for %d output components, and no objective term "
        "weighs the actuated joints' posture: the %d free direction(s) of the motion are fixed "
        "only by the control effort, whose optimum can be far from the initial guess (the SQP "
        "then crawls); add {type: posture, weight: 1.0, reference: seed} to the task's "
        "'objective' to keep the motion near the seed's branch",
        system.nu,
        system.ny,
        system.nu - system.ny,
    )


def rigid_guess(nlp, seed: dict[str, float] | None = None, node_by_node: bool = False) -> np.ndarray:
    """The quasi-static initial iterate for ``nlp`` (flat, length ``nlp.n_store``).

    ``node_by_node``: solve node after node even where :func:`solve_all_nodes` applies
    (the same iterate to rounding, several times slower: the reference it is checked
    against).

    Raises:
        CountError: the counts of actuators, outputs and closures are not well-posed
            (with the objective: redundant actuation needs a term that weighs it).
        SingularOutputError: the output Jacobian loses rank (outputs, joints, node).
        UnreachablePathError: naming the output, node, time and distance where IK fails.
        StaticEquilibriumError: no static equilibrium of an elastic joint at a node.
    """
    system = nlp.system
    own = system.initial_guess(nlp, seed)  # e.g. the absolute-coordinate formulation
    if own is not None:
        return own
    from ffplanner.transcription.nlp import check_counts

    model = system.model
    N = nlp.N
    q = system.q_rest.copy()
    for name, val in (seed or {}).items():
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = val
        elif jm.nq == 2 and jm.nv == 1:
            q[jm.idx_q : jm.idx_q + 2] = (np.cos(val), np.sin(val))
    kin_cols = guess_columns(system)
    statics = static_coordinates(system)
    cols = np.array(sorted(set(kin_cols.tolist()) | set(statics.tolist())), dtype=int)
    m = system.nlam
    if m:  # a redundant closure is named before the counts it spoils
        check_closures(system, q)
    check_counts(system, nlp.problem.objectives)
    _warn_effort_only(system, nlp.wq)
    solved = None if node_by_node else solve_all_nodes(nlp, q)
    if solved is None:
        Q, V, QDD = _node_by_node(system, nlp, q, cols, kin_cols, statics)
    else:
        Q, V, QDD = _rates(system, nlp, *solved, cols)
    check_closures(system, Q[0])
    A = nlp.options.scheme.pseudo_accelerations(QDD)
    U = np.empty((N, system.nu))
    lam = np.zeros((N, m))
    if not m:  # u = A⁺ τ
        tau = np.array([system.inverse_dynamics(Q[k], V[k], QDD[k]) for k in range(N)])
        return nlp.join(Q, V, QDD, A, lam, tau @ np.linalg.pinv(system.A).T)
    for k in range(N):  # A u − Bᵀ λ = τ in the least-squares sense
        tau = system.inverse_dynamics(Q[k], V[k], QDD[k])
        B = system.closure(Q[k])[1]
        sol = np.linalg.lstsq(np.hstack([system.A, -B.T]), tau, rcond=None)[0]
        U[k], lam[k] = sol[: system.nu], sol[system.nu :]
    return nlp.join(Q, V, QDD, A, lam, U)


def _node_by_node(system, nlp, q: np.ndarray, cols, kin_cols, statics):
    """``(Q, V, QDD)`` node by node: Newton at each node from the previous node's Taylor
    predictor, so the inverse-kinematics branch is followed from the seed; raises the
    guess's errors at the first node that fails."""
    model, N, m = system.model, nlp.N, system.nlam
    Q = np.empty((N, system.nq))
    V = np.zeros((N, system.nv))
    QDD = np.zeros((N, system.nv))
    zeros_m = np.zeros(m + len(statics))  # closure and statics rows: no motion of their own
    for k in range(N):
        tk = float(nlp.t[k])
        q_start = q
        q, res, J = _solve_ik(system, q, nlp.y_des[k], cols, statics=statics)
        err = -res
        if np.max(np.abs(err)) > 1e-8:
            # rank loss first: a singular output choice is not an unreachable target
            raise (
                singular_output(system, q, kin_cols, k, tk, SINGULAR_FAILED)
                or singular_output(system, q_start, kin_cols, k, tk, SINGULAR_FAILED)
                or _unreachable(system, k, tk, err, statics)
            )
        singular = singular_output(system, q, kin_cols, k, tk, SINGULAR_SOLVED, J)
        if singular is not None:
            raise singular
        Q[k] = q
        Jc = J[:, cols]
        pinv = (
            np.linalg.inv(Jc)
            if Jc.shape[0] == Jc.shape[1] and np.linalg.cond(Jc) < 1e10
            else np.linalg.pinv(Jc)
        )
        V[k, cols] = pinv @ np.concatenate([nlp.yd_des[k], zeros_m])
        # the statics rows' own drift (d/dt of their Jacobian) is left out: a guess
        drift = np.concatenate(
            [system.frame_velocity_drift(q, V[k]), velocity_drift(system, q, V[k]), np.zeros(len(statics))]
        )
        QDD[k, cols] = pinv @ (np.concatenate([nlp.ydd_des[k], zeros_m]) - drift)
        if k + 1 < N:  # predictor for the next node: Newton then needs one or two steps
            dt = nlp.t[k + 1] - nlp.t[k]
            q = pin.integrate(model, q, dt * V[k] + 0.5 * dt * dt * QDD[k])
    return Q, V, QDD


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
    """The solution of :func:`_node_by_node` with the node loop's work moved out of it:
    a sweep takes each node near its solution by Newton steps from an extrapolation of
    the previous nodes (following the branch from the seed as that predictor does), then
    all nodes are polished together to the same tolerance by Newton steps on one
    evaluation of all nodes each. Returns the configurations and the stacked Jacobians
    there (N, rows, nv), or ``None`` — then the node-by-node solve runs, which also
    names any failure — for a model other than the plain one (Lie-group coordinates,
    loop closures, more unknowns than rows: the solution would then depend on the path
    of the iterates), a large or capped step, no convergence or a near-singular output.

    Args:
        q: the start of the first node's Newton solve (the seeded rest configuration).
    """
    system = nlp.system
    N, nv, ny = nlp.N, system.nv, system.ny
    kin_cols, statics = guess_columns(system), static_coordinates(system)
    cols = np.union1d(kin_cols, statics).astype(int)
    if not system.is_euclidean or system.nlam or ny + len(statics) != len(cols) or N < 2:
        return None
    t, Yd = nlp.t, nlp.y_des
    Q = np.empty((N, nv))
    Q[0], res, _ = _solve_ik(system, q, Yd[0], cols, statics=statics)
    if np.max(np.abs(res)) > 1e-8:
        return None
    try:
        inv, fresh = None, 0  # the sweep's Jacobian inverse and the node it is from
        W = _extrapolation_weights(t)
        for k in range(1, N):
            q0 = q = W[k] @ Q[k - 3 : k] if k > 2 else _extrapolate(t, Q, k)
            for i in range(_SWEEP_STEPS):
                if inv is None or i or k - fresh >= _CHORD_NODES:
                    res, J = _stacked(system, q, Yd[k], statics)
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
    """The residual of :func:`_stacked` alone (no derivatives: the sweep's chord steps)."""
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


def _rates(system, nlp, Q: np.ndarray, J: np.ndarray, cols) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Q, V, QDD)`` from the solved configurations and their Jacobians, as
    :func:`_node_by_node` computes them node by node (no closures here)."""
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
