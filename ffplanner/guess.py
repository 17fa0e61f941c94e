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

from .errors import UnreachablePathError


def _solve_ik(system, q0: np.ndarray, y_target: np.ndarray, cols: np.ndarray,
              iters: int = 100, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    q = q0.copy()
    for _ in range(iters):
        y, J = system.output_and_jacobian(q)
        err = y_target - y
        if np.max(np.abs(err)) < tol:
            break
        Ja = J[:, cols]
        lam = 1e-10 + 1e-3 * float(err @ err)
        dq_a = Ja.T @ np.linalg.solve(Ja @ Ja.T + lam * np.eye(len(err)), err)
        step = np.zeros(system.nv)
        step[cols] = dq_a
        nrm = np.linalg.norm(step)
        if nrm > 0.5:
            step *= 0.5 / nrm
        q = pin.integrate(system.model, q, step)
    return q, system.output(q) - y_target


def rigid_guess(nlp, seed: dict[str, float] | None = None) -> np.ndarray:
    """The rigid-machine initial iterate for ``nlp`` (flat, length ``nlp.n_store``).

    Raises:
        UnreachablePathError: naming the output, node and time where IK fails.
    """
    system = nlp.system
    model = system.model
    N = nlp.N
    q = system.q_rest.copy()
    for name, val in (seed or {}).items():
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = val
        elif jm.nq == 2 and jm.nv == 1:
            q[jm.idx_q:jm.idx_q + 2] = (np.cos(val), np.sin(val))
    cols = system.actuated_v
    Q = np.empty((N, system.nq))
    V = np.zeros((N, system.nv))
    QDD = np.zeros((N, system.nv))
    for k in range(N):
        q, err = _solve_ik(system, q, nlp.y_des[k], cols)
        if np.max(np.abs(err)) > 1e-8:
            worst = int(np.argmax(np.abs(err)))
            labels = system.output_labels()
            raise UnreachablePathError(labels[worst].split(".")[0], k, float(nlp.t[k]),
                                       float(np.max(np.abs(err))))
        Q[k] = q
        _, J = system.output_and_jacobian(q)
        Ja = J[:, cols]
        pinv = np.linalg.pinv(Ja)
        V[k, cols] = pinv @ nlp.yd_des[k]
        drift = system.frame_velocity_drift(q, V[k])
        QDD[k, cols] = pinv @ (nlp.ydd_des[k] - drift)
    A = nlp.options.scheme.pseudo_accelerations(QDD)
    U = np.empty((N, system.nu))
    for k in range(N):
        tau = system.inverse_dynamics(Q[k], V[k], QDD[k])
        U[k] = np.linalg.lstsq(system.A, tau, rcond=None)[0]
    lam = np.zeros((N, system.nlam))
    return nlp.join(Q, V, QDD, A, lam, U)
