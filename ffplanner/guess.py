"""Initial guess: the rigid machine (passive joints held at rest) along the path.

At every node the actuated coordinates solve ``y(q) = y_d(t_k)`` by damped Newton,
each node starting from the previous one so the inverse-kinematics branch is
followed continuously from the seed. Velocities and accelerations come from the
output Jacobian (``J v = ẏ_d``, ``J qdd = ÿ_d − J̇ v``), the pseudo-accelerations from
the generalized-α recursion and ``u`` from the rigid inverse dynamics.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import AssemblyError, UnreachablePathError


def _stacked(system, q: np.ndarray, y_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residual ``[y(q) − y_target; Φ(q)]`` and its Jacobian (ny + m, nv)."""
    y, J = system.output_and_jacobian(q)
    if not system.nlam:
        return y - y_target, J
    phi, B = system.closure(q)
    return np.concatenate([y - y_target, phi]), np.vstack([J, B])


def _solve_ik(system, q0: np.ndarray, y_target: np.ndarray, cols: np.ndarray,
              iters: int = 100, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    q = q0.copy()
    for _ in range(iters):
        res, J = _stacked(system, q, y_target)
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
    return q, _stacked(system, q, y_target)[0]


def _closure_drift(system, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``Ḃ v`` of the position rows of the closures (orientation rows: 0), shape (m,)."""
    if not system.nlam:
        return np.zeros(0)
    model, data = system.model, system.data
    pin.forwardKinematics(model, data, q, v, np.zeros(system.nv))
    pin.updateFramePlacements(model, data)
    out = []
    for c in system.closures:
        aa = pin.getFrameClassicalAcceleration(model, data, c.frame_a_id, pin.LOCAL_WORLD_ALIGNED)
        ab = pin.getFrameClassicalAcceleration(model, data, c.frame_b_id, pin.LOCAL_WORLD_ALIGNED)
        out.append((aa.linear - ab.linear)[list(c.axes)])
        if c.kind == "weld":
            out.append(np.zeros(3))
    return np.concatenate(out)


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
        r = np.linalg.matrix_rank(B[:start + c.size], tol=1e-9)
        if r < rank + c.size:
            raise AssemblyError(
                f"loop closure '{c.name}' is redundant at the initial guess: its {c.size} rows add "
                f"only {r - rank} to the rank of the constraint Jacobian B; remove it or constrain "
                "fewer directions (a planar loop needs 'planar_point', not 'point')", c.name)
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


def rigid_guess(nlp, seed: dict[str, float] | None = None) -> np.ndarray:
    """The rigid-machine initial iterate for ``nlp`` (flat, length ``nlp.n_store``).

    Raises:
        UnreachablePathError: naming the output, node and time where IK fails.
    """
    system = nlp.system
    if hasattr(system, "initial_guess"):  # e.g. the absolute-coordinate formulation
        return system.initial_guess(nlp, seed)
    model = system.model
    N = nlp.N
    q = system.q_rest.copy()
    for name, val in (seed or {}).items():
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = val
        elif jm.nq == 2 and jm.nv == 1:
            q[jm.idx_q:jm.idx_q + 2] = (np.cos(val), np.sin(val))
    cols = guess_columns(system)
    m = system.nlam
    if m:
        from .transcription import check_counts

        check_closures(system, q)
        check_counts(system)
    Q = np.empty((N, system.nq))
    V = np.zeros((N, system.nv))
    QDD = np.zeros((N, system.nv))
    zeros_m = np.zeros(m)
    for k in range(N):
        q, err = _solve_ik(system, q, nlp.y_des[k], cols)
        if np.max(np.abs(err)) > 1e-8:
            worst = int(np.argmax(np.abs(err)))
            if worst >= system.ny:  # a closure row
                name = _closure_of_row(system, worst - system.ny)
                res = float(np.max(np.abs(err[system.ny:])))
                raise AssemblyError(
                    f"loop closure '{name}' cannot be assembled at node {k} (t = {nlp.t[k]:.4f} s): "
                    f"the rigid guess leaves a closure residual of {res:.3e} m; check the closure's "
                    "frames and the initial-guess seed", name, k, float(nlp.t[k]), res)
            labels = system.output_labels()
            raise UnreachablePathError(labels[worst].split(".")[0], k, float(nlp.t[k]),
                                       float(np.max(np.abs(err))))
        Q[k] = q
        _, J = _stacked(system, q, nlp.y_des[k])
        Jc = J[:, cols]
        pinv = np.linalg.inv(Jc) if Jc.shape[0] == Jc.shape[1] and \
            np.linalg.cond(Jc) < 1e10 else np.linalg.pinv(Jc)
        V[k, cols] = pinv @ np.concatenate([nlp.yd_des[k], zeros_m])
        drift = np.concatenate([system.frame_velocity_drift(q, V[k]), _closure_drift(system, q, V[k])])
        QDD[k, cols] = pinv @ (np.concatenate([nlp.ydd_des[k], zeros_m]) - drift)
        if k + 1 < N:  # predictor for the next node: Newton then needs one or two steps
            dt = nlp.t[k + 1] - nlp.t[k]
            q = pin.integrate(model, q, dt * V[k] + 0.5 * dt * dt * QDD[k])
    check_closures(system, Q[0])
    A = nlp.options.scheme.pseudo_accelerations(QDD)
    U = np.empty((N, system.nu))
    A_pinv = np.linalg.pinv(system.A)
    lam = np.zeros((N, m))
    for k in range(N):
        tau = system.inverse_dynamics(Q[k], V[k], QDD[k])
        if m:  # A u − Bᵀ λ = τ in the least-squares sense
            B = system.closure(Q[k])[1]
            sol = np.linalg.lstsq(np.hstack([system.A, -B.T]), tau, rcond=None)[0]
            U[k], lam[k] = sol[:system.nu], sol[system.nu:]
        else:
            U[k] = A_pinv @ tau
    return nlp.join(Q, V, QDD, A, lam, U)
