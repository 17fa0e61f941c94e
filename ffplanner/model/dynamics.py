"""The model's true forward dynamics, as the replays and the accuracy estimate integrate
it: Pinocchio's ABA with the passive joints' springs and dampers added, and for closed
loops the index-1 constraint dynamics with Baumgarte stabilization."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner.model.closures import velocity_drift
from ffplanner.model.system import System


def forward_dynamics(
    system: System, data: pin.Data, q: np.ndarray, v: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """``qdd = ABA(q, v, A u − K (q − q_rest) − D v)`` [m/s² or rad/s²], shape (nv,).

    Pinocchio's ABA knows no springs or dampers: the passive joints' forces are added
    to the joint torques here. ``data`` is a ``system.model.createData()`` of the caller.
    """
    tau = system.A @ u - system.K * system.elastic_displacement(q) - system.D * v
    return pin.aba(system.model, data, q, v, tau)


def constrained_dynamics(
    system: System, data: pin.Data, q: np.ndarray, v: np.ndarray, u: np.ndarray, omega: float = 20.0
) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations and multipliers of a closed-loop system, shapes (nv,), (m,).

    Solves the index-1 KKT system ``[M Bᵀ; B 0] [qdd; λ] = [A u − n; −Ḃv − 2ω B v − ω² Φ]``
    with ``n = RNEA(q, v, 0) + K (q − q_rest) + D v`` (Pinocchio CRBA/RNEA; springs,
    dampers added here), ``Φ, B`` the loop closures and Baumgarte stabilization ``ω``
    [rad/s]. ``Ḃ v`` is the difference of the frames' classical accelerations at
    ``qdd = 0`` for point closures, central differences of ``B`` along ``v`` otherwise.
    """
    model = system.model
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    n = (
        pin.rnea(model, data, q, v, np.zeros(system.nv))
        + system.K * system.elastic_displacement(q)
        + system.D * v
    )
    phi, B = system.closure(q)
    bdot_v = velocity_drift(system, q, v)
    m = len(phi)
    kkt = np.block([[M, B.T], [B, np.zeros((m, m))]])
    rhs = np.concatenate([system.A @ u - n, -bdot_v - 2 * omega * (B @ v) - omega**2 * phi])
    sol = np.linalg.solve(kkt, rhs)
    return sol[: system.nv], sol[system.nv :]
