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
from ffplanner.model.urdf_model import with_joint_values
from ffplanner.transcription.guess_nodes import (
    SINGULAR_FAILED,
    SINGULAR_SOLVED,
    guess_columns,
    node_rates,
    solve_all_nodes,
    solve_ik,
    stacked,
    static_coordinates,
)

_log = logging.getLogger(__name__)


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


def _restricted_svd(system, q: np.ndarray, cols: np.ndarray, rows: int, J: np.ndarray | None = None):
    """``(U, σ, Vᵀ)`` of the first ``rows`` rows of ``[J_y; B]`` at ``q`` over the columns
    ``cols`` (``J``: those rows when already evaluated), or ``None`` when they are more
    than the columns or empty."""
    if J is None:
        J = stacked(system, q, np.zeros(system.ny))[1]
    Jc = J[:rows, cols]
    if Jc.shape[0] > Jc.shape[1] or not Jc.size:
        return None
    return np.linalg.svd(Jc, full_matrices=False)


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
    svd = _restricted_svd(system, q, cols, system.ny + system.nlam, J)
    if svd is None:
        return None
    U, sv, Vt = svd
    smax, smin = float(sv[0]), float(sv[-1])
    if smin > threshold * max(smax, 1.0):
        return None
    rows = system.output_labels() + [f"closure {_closure_of_row(system, i)}" for i in range(system.nlam)]
    u, v = np.abs(U[:, -1]), np.abs(Vt[-1])
    names = system.coordinate_names
    outs = [rows[i] for i in np.flatnonzero(u > 0.2 * u.max())]
    joints = [f"{names[cols[i]]} ({Vt[-1, i]:+.2f})" for i in np.flatnonzero(v > 0.2 * v.max())]
    held = [names[i] for i in np.setdiff1d(np.arange(system.nv), cols)]
    structural = _singular_everywhere(system, q, cols)
    return SingularOutputError(node, time, outs, joints, smin, smax, held if structural else None)


#: rank lost at every pose tried: the smallest singular value under this fraction of the
#: largest (a structural loss is at rounding level: the Panda with joint 4 held, 1.7e-16)
STRUCTURAL = 1e-9


def _singular_everywhere(system, q: np.ndarray, cols: np.ndarray, samples: int = 4) -> bool:
    """Whether ``J_y`` over ``cols`` has lost rank at ``samples`` poses around ``q`` too
    (every coordinate moved by up to 1 rad, seeded): a loss of the output choice and the
    joints held, not of the pose (the Panda with its elbow held keeps the shoulder-wrist
    distance at every pose). Not on closed loops (the poses would leave the loop)."""
    if system.nlam:
        return False
    rng = np.random.default_rng(0)
    for _ in range(samples):
        qs = pin.integrate(system.model, q, rng.uniform(-1.0, 1.0, system.nv))
        svd = _restricted_svd(system, qs, cols, system.ny)
        if svd is None or svd[1][-1] > STRUCTURAL * max(float(svd[1][0]), 1.0):
            return False
    return True


#: an output Jacobian over the actuated joints whose smallest singular value is below
#: this fraction of its largest is named as the cause of an unreachable target (the
#: xArm7 with joint 4 elastic: 4e-3 of 1.9 at the seed, the spring's 0.05 rad of sag
#: at the start out of the other joints' reach)
ILL_CONDITIONED = 1e-2


def _conditioning_hint(system, q: np.ndarray, cols: np.ndarray, k: int) -> str | None:
    """Why a target near ``q`` is out of reach when the actuated joints ``cols`` are
    near a singular pose there (``None`` when they are not)."""
    svd = _restricted_svd(system, q, cols, system.ny)
    if svd is None:
        return None
    sv = svd[1]
    if sv[-1] >= ILL_CONDITIONED * sv[0]:
        return None
    sing = (
        "the output Jacobian over the actuated joints is nearly singular there (smallest "
        f"singular value {sv[-1]:.2g} against {sv[0]:.2g})"
    )
    if k == 0:
        return (
            f"{sing}, so they cannot take up the elastic joints' static deflection under gravity "
            "at the path's start: start the path (and the seed) farther from that singular pose, "
            "or hold fewer output components"
        )
    return (
        f"{sing}: the path runs into a singular pose (the workspace's boundary or a singularity "
        "of the actuated joints); move the path, or choose a seed on another branch"
    )


def _unreachable(system, k: int, t: float, err: np.ndarray, statics: np.ndarray, hint: str | None = None):
    """The error for a node where Newton left ``err``: a closure, a static equilibrium
    or an output target, with the distance in that row's unit (``hint``: the cause, for
    an output target)."""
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
        o.name, k, t, dist, "rad" if o.kind == "orientation" else "m", o.components[worst - sl.start], hint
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

    N = nlp.N
    q = with_joint_values(system.model, system.q_rest, seed or {})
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
        Q, V, QDD = node_rates(system, nlp, *solved, cols)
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
        q, res, J = solve_ik(system, q, nlp.y_des[k], cols, statics=statics)
        err = -res
        if np.max(np.abs(err)) > 1e-8:
            # rank loss first: a singular output choice is not an unreachable target
            raise (
                singular_output(system, q, kin_cols, k, tk, SINGULAR_FAILED)
                or singular_output(system, q_start, kin_cols, k, tk, SINGULAR_FAILED)
                or _unreachable(system, k, tk, err, statics, _conditioning_hint(system, q_start, kin_cols, k))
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
