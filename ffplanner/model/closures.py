"""Kinematic loop closures ``Φ(q) = 0`` (Eq. 2) between pairs of frames of the spanning tree.

Kinds:
- ``planar_point``: the two frame origins coincide in the machine's plane (2 rows);
  for planar mechanisms — a 3-D point closure would add an identically zero row and
  make the KKT matrix singular (docs/verification.md);
- ``point``: the origins coincide in 3-D (3 rows);
- ``weld``: origins coincide and orientations agree, ``log3(R_aᵀ R_b) = 0`` (6 rows).

``B = ∂Φ/∂q`` comes from Pinocchio's frame Jacobians; the term ``∂(Bᵀλ)/∂q = Σ λ_i ∇²Φ_i``
from its kinematic Hessians (positions; Pinocchio's layout of the kinematic Hessian applies) and, for the
orientation rows of a weld, from central differences of their analytic Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ffplanner.model.urdf_model import frame_id

KINDS = ("planar_point", "point", "weld")
_PLANE_AXES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


@dataclass(frozen=True)
class Closure:
    """A loop closure between frames ``frame_a`` and ``frame_b`` (ids resolved)."""

    name: str
    frame_a: str
    frame_b: str
    frame_a_id: int
    frame_b_id: int
    kind: str
    axes: tuple[int, ...]

    @property
    def size(self) -> int:
        return len(self.axes) + (3 if self.kind == "weld" else 0)


def make_closure(
    name: str, model: pin.Model, frame_a: str, frame_b: str, kind: str, plane: str | None
) -> Closure:
    axes = _PLANE_AXES[plane or "xy"] if kind == "planar_point" else (0, 1, 2)
    return Closure(
        name, frame_a, frame_b, frame_id(model, frame_a), frame_id(model, frame_b), kind, tuple(axes)
    )


def _jacobians(model, data, fid):
    return pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)


def evaluate(system, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Φ(q)`` (m,) and ``B = ∂Φ/∂q`` (m, nv) for all closures of ``system``."""
    model, data = system.model, system.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    phis, rows = [], []
    for c in system.closures:
        Ma, Mb = data.oMf[c.frame_a_id], data.oMf[c.frame_b_id]
        Ja, Jb = _jacobians(model, data, c.frame_a_id), _jacobians(model, data, c.frame_b_id)
        ax = list(c.axes)
        phis.append(Ma.translation[ax] - Mb.translation[ax])
        rows.append(Ja[ax] - Jb[ax])
        if c.kind == "weld":
            R = Ma.rotation.T @ Mb.rotation
            phis.append(pin.log3(R))
            rows.append(pin.Jlog3(R) @ Mb.rotation.T @ (Jb[3:] - Ja[3:]))
    if not phis:
        return np.zeros(0), np.zeros((0, system.nv))
    return np.concatenate(phis), np.vstack(rows)


def force_derivative(system, q: np.ndarray, lam: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """``∂(Bᵀλ)/∂q = Σ_i λ_i ∇²Φ_i`` (nv, nv)."""
    model, data = system.model, system.data
    nv = system.nv
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointKinematicHessians(model, data, q)
    H = np.zeros((nv, nv))
    i = 0
    weld = False
    for c in system.closures:
        Ha = pin.getFrameKinematicHessian(model, data, c.frame_a_id, pin.LOCAL_WORLD_ALIGNED)
        Hb = pin.getFrameKinematicHessian(model, data, c.frame_b_id, pin.LOCAL_WORLD_ALIGNED)
        Ha = Ha.ravel(order="C").reshape((6, nv, nv), order="F")
        Hb = Hb.ravel(order="C").reshape((6, nv, nv), order="F")
        for r in c.axes:
            H += lam[i] * (Ha[r] - Hb[r])
            i += 1
        if c.kind == "weld":
            weld = True
            i += 3
    if weld:
        # orientation rows: central differences of the analytic Jacobian rows
        mask = np.zeros(len(lam))
        j = 0
        for c in system.closures:
            j += len(c.axes)
            if c.kind == "weld":
                mask[j : j + 3] = 1.0
                j += 3
        lw = lam * mask
        for k in range(nv):
            e = np.zeros(nv)
            e[k] = step
            Bp = evaluate(system, pin.integrate(model, q, e))[1]
            Bm = evaluate(system, pin.integrate(model, q, -e))[1]
            H[:, k] += (Bp - Bm).T @ lw / (2 * step)
    return H


def velocity_drift(system, q: np.ndarray, v: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """``Ḃ v``, the closures' acceleration at ``qdd = 0``, shape (m,): the difference of
    the frames' classical accelerations for point closures; for welds (orientation rows)
    the central difference of ``B`` along ``v`` for every row."""
    if not system.nlam:
        return np.zeros(0)
    model, data = system.model, system.data
    if all(c.kind in ("planar_point", "point") for c in system.closures):
        pin.forwardKinematics(model, data, q, v, np.zeros(system.nv))
        pin.updateFramePlacements(model, data)
        parts = []
        for c in system.closures:
            acc = [
                pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear
                for f in (c.frame_a_id, c.frame_b_id)
            ]
            parts.append((acc[0] - acc[1])[list(c.axes)])
        return np.concatenate(parts)
    Bp = evaluate(system, pin.integrate(model, q, step * v))[1]
    Bm = evaluate(system, pin.integrate(model, q, -step * v))[1]
    return (Bp - Bm) @ v / (2 * step)
