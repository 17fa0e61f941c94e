"""The exact Hessian's dynamics blocks on a vector space, from raw RNEA derivatives
(:meth:`ffplanner.model.system.System.dynamics_hessian` calls it when every joint is
Euclidean)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def euclidean_dynamics_hessian(
    model: pin.Model,
    data: pin.Data,
    model0: pin.Model,
    data0: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    qdd: np.ndarray,
    mu: np.ndarray,
    step: float,
) -> np.ndarray:
    """Second derivative of ``μᵀ r(q, v, qdd)`` over ``(q, v, qdd)``, shape (3 nv, 3 nv).

    ``model0``/``data0``: a gravity-free copy for the mass-matrix derivative. The
    springs and dampers add ``K`` and ``D`` to the first derivatives, constants that drop
    out of the second ones, so each call is a bare ``computeRNEADerivatives`` (the exact
    Hessian's evaluation on the elastic chains was mostly the copies and sums of the
    full derivative). Blocks as in ``System.dynamics_hessian``: ``qdd``-``q`` exact,
    ``v``-``v`` by polarization, ``q``-``q`` and ``v``-``q`` central differences of the
    analytic gradient with step ``step`` [rad or m].
    """
    nv = model.nv
    rd = pin.computeRNEADerivatives
    H = np.zeros((3 * nv, 3 * nv))
    zero = np.zeros(nv)
    dMmu = rd(model0, data0, q, zero, mu)[0]
    H[2 * nv :, :nv] = dMmu
    H[:nv, 2 * nv :] = dMmu.T
    eye = np.eye(nv)
    for j in range(nv):
        H[nv : 2 * nv, nv + j] = rd(model0, data0, q, eye[j], zero)[1].T @ mu
    for j in range(nv):
        dqp, dvp, _ = rd(model, data, q + step * eye[j], v, qdd)
        gq, gv = dqp.T @ mu, dvp.T @ mu
        dqm, dvm, _ = rd(model, data, q - step * eye[j], v, qdd)
        H[:nv, j] = (gq - dqm.T @ mu) / (2 * step)
        H[nv : 2 * nv, j] = (gv - dvm.T @ mu) / (2 * step)
    H[:nv, nv : 2 * nv] = H[nv : 2 * nv, :nv].T
    H[:nv, :nv] = 0.5 * (H[:nv, :nv] + H[:nv, :nv].T)
    return H
