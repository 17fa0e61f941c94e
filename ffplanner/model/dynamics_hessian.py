"""The exact Hessian's dynamics blocks, from RNEA derivatives
(:meth:`ffplanner.model.system.System.dynamics_hessian`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin


def dynamics_hessian(
    model0: pin.Model,
    data0: pin.Data,
    q: np.ndarray,
    mu: np.ndarray,
    qv_gradient: Callable[[np.ndarray], np.ndarray],
    shift: Callable[[np.ndarray, np.ndarray], np.ndarray],
    step: float,
) -> np.ndarray:
    """Second derivative of ``μᵀ r(q, v, qdd)`` over ``(q, v, qdd)``, shape (3 nv, 3 nv).

    Exact blocks: ``qdd``-``qdd`` is zero (r is linear in qdd); ``qdd``-``q`` is
    ``∂(M μ)/∂q``, the RNEA derivative at ``(q, 0, μ)`` on ``model0``/``data0`` (a
    gravity-free copy); ``v``-``v`` comes by polarization of the (quadratic in v)
    velocity derivative. ``q``-``q`` and ``v``-``q`` are central differences, step
    ``step`` [rad or m] along each tangent direction (``shift(q, δ)``), of
    ``qv_gradient(q) = ∂(μᵀ r)/∂(q, v)`` (2 nv,) at the caller's ``v`` and ``qdd``
    (Pinocchio exposes no second-order RNEA derivative in Python).
    """
    nv = model0.nv
    rd = pin.computeRNEADerivatives
    H = np.zeros((3 * nv, 3 * nv))
    zero = np.zeros(nv)
    dMmu = rd(model0, data0, q, zero, mu)[0]
    H[2 * nv :, :nv] = dMmu
    H[:nv, 2 * nv :] = dMmu.T
    eye = np.eye(nv)
    for j in range(nv):  # dtau_dv(q, v) is linear in v
        H[nv : 2 * nv, nv + j] = rd(model0, data0, q, eye[j], zero)[1].T @ mu
    for j in range(nv):
        e = step * eye[j]
        H[: 2 * nv, j] = (qv_gradient(shift(q, e)) - qv_gradient(shift(q, -e))) / (2 * step)
    H[:nv, nv : 2 * nv] = H[nv : 2 * nv, :nv].T
    H[:nv, :nv] = 0.5 * (H[:nv, :nv] + H[:nv, :nv].T)
    return H
