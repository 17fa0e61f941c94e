"""Output values and their derivatives from Pinocchio's kinematics: positions and
orientations of frames, in the world or relative to another frame (:class:`Output`)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner import native
from ffplanner.model.spec import Output
from ffplanner.native import OutputSpec


class OutputKinematics:
    """The outputs of one model, evaluated on its data (shared with the system).

    ``slots`` lists, per output, its rows of ``y`` and, for world-frame positions, the
    rows of the frame's translation (``None`` for the others, which go through
    :meth:`value` and :meth:`jacobian`).
    """

    def __init__(self, model: pin.Model, data: pin.Data, outputs: list[Output]) -> None:
        self.model, self.data, self.outputs = model, data, list(outputs)
        self.nv = model.nv
        self.ny = sum(o.size for o in self.outputs)
        self.slots: list[tuple[Output, slice, np.ndarray | None]] = []
        i = 0
        for o in self.outputs:
            self.slots.append((o, slice(i, i + o.size), np.array(o.rows) if o.plain else None))
            i += o.size
        # the rows of y whose second derivatives come from the kinematic Hessians (world
        # positions), and the others (central differences of their analytic Jacobian)
        self._plain = [(o, sl, rows) for o, sl, rows in self.slots if rows is not None]
        self._fd_rows = np.array(
            [i for _, sl, rows in self.slots if rows is None for i in range(sl.start, sl.stop)], int
        )
        #: for outputs that are all world-frame positions, what the batched node
        #: evaluation needs (:meth:`_fast_position_setup`); ``None`` otherwise
        self.fast_positions = self._fast_position_setup()
        #: the outputs as the compiled node loop takes them (``None``: no outputs)
        self.native_spec = self._native_setup()

    def fill(self, y: np.ndarray, J: np.ndarray) -> None:
        """Write ``y`` (ny,) and ``∂y/∂q`` (ny, nv) from the data's joint Jacobians and
        frame placements (computed by the caller)."""
        model, data = self.model, self.data
        for o, sl, rows in self.slots:
            if rows is not None:  # world-frame position: straight from Pinocchio
                y[sl] = data.oMf[o.frame_id].translation[rows]
                J[sl] = pin.getFrameJacobian(model, data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)[rows]
            else:
                y[sl] = self.value(o)
                J[sl] = self.jacobian(o)

    def kinematics(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def value(self, o: Output) -> np.ndarray:
        """One output's value from ``data.oMf`` (kinematics done)."""
        M = self.data.oMf[o.frame_id]
        if o.relative_to is not None:
            M = self.data.oMf[o.relative_id].actInv(M)
        if o.kind == "position":
            return M.translation[o.rows]
        return pin.log3(o.reference_matrix.T @ M.rotation)[o.rows]

    def jacobian(self, o: Output) -> np.ndarray:
        """One output's Jacobian (joint Jacobians and frame placements computed).

        Orientation: ``y = log3(R_refᵀ R)``, ``∂y/∂q = Jlog3(R_refᵀ R) J_ω,local``.
        """
        if o.plain:
            return pin.getFrameJacobian(self.model, self.data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)[o.rows]
        if o.relative_to is None:
            E = o.reference_matrix.T @ self.data.oMf[o.frame_id].rotation
            Jl = pin.getFrameJacobian(self.model, self.data, o.frame_id, pin.LOCAL)[3:]
            return (pin.Jlog3(E) @ Jl)[o.rows]
        Mr, Mf = self.data.oMf[o.relative_id], self.data.oMf[o.frame_id]
        Rr = Mr.rotation
        if o.kind == "position":
            # d/dt R_rᵀ (p_f − p_r) = R_rᵀ (v_f − v_r) + [p]× ω_r,local
            Jf = pin.getFrameJacobian(self.model, self.data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)
            Jr = pin.getFrameJacobian(self.model, self.data, o.relative_id, pin.LOCAL_WORLD_ALIGNED)
            p = Rr.T @ (Mf.translation - Mr.translation)
            return (Rr.T @ (Jf[:3] - Jr[:3]) + pin.skew(p) @ (Rr.T @ Jr[3:]))[o.rows]
        # R = R_rᵀ R_f: body angular velocity ω_f,local − Rᵀ ω_r,local
        R = Rr.T @ Mf.rotation
        Jf = pin.getFrameJacobian(self.model, self.data, o.frame_id, pin.LOCAL)[3:]
        Jr = pin.getFrameJacobian(self.model, self.data, o.relative_id, pin.LOCAL)[3:]
        return (pin.Jlog3(o.reference_matrix.T @ R) @ (Jf - R.T @ Jr))[o.rows]

    def output(self, q: np.ndarray) -> np.ndarray:
        """Output vector ``y(q)`` [m for positions, rad for orientations], shape (ny,)."""
        self.kinematics(q)
        return np.concatenate([self.value(o) for o in self.outputs]) if self.outputs else np.zeros(0)

    def output_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y(q)`` and ``∂y/∂q`` (ny, nv) from one kinematics pass."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        y = np.empty(self.ny)
        J = np.empty((self.ny, self.nv))
        self.fill(y, J)
        return y, J

    def second_derivatives(
        self, q: np.ndarray, v: np.ndarray, w: np.ndarray, step: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """``∂(J_y(q) v)/∂q`` (ny, nv) and ``Σ_i w_i ∂²y_i/∂q²`` (nv, nv) from one
        kinematic-Hessian pass (the stabilized servo rows need both); orientation and
        relative rows by central differences of their analytic Jacobian."""
        dJv, H = self.second_derivatives_all(q[None], v[None], w[None], step)
        return dJv[0], H[0]

    def second_derivatives_all(
        self, Q: np.ndarray, V: np.ndarray, W: np.ndarray, step: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`second_derivatives` at every row of ``Q`` (N, nq), ``V``, ``W``: shapes
        (N, ny, nv) and (N, nv, nv). The kinematic Hessians node by node; the central
        differences of all nodes' orientation and relative rows from one batch of
        perturbed configurations (:meth:`jacobians_at`), in the compiled loop where it is
        built (2 nv output Jacobians per node were most of a stabilized iteration)."""
        model, data = self.model, self.data
        N, nv = len(Q), self.nv
        dJv = np.zeros((N, self.ny, nv))
        H = np.zeros((N, nv, nv))
        plain, rot = self._plain, self._fd_rows
        for k in range(N) if plain else ():
            pin.computeJointJacobians(model, data, Q[k])
            pin.updateFramePlacements(model, data)
            pin.computeJointKinematicHessians(model, data, Q[k])
            for o, sl, rows in plain:
                Hk = pin.getFrameKinematicHessian(model, data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)
                Hk = Hk.ravel(order="C").reshape((6, nv, nv), order="F")[rows]  # ∂J[r, j]/∂q_n
                dJv[k, sl] = np.einsum("j,rjn->rn", V[k], Hk)
                H[k] += np.tensordot(W[k, sl], Hk, axes=1)
        if rot.size:
            E = step * np.eye(nv)
            if model.nq == nv:  # vector-space coordinates: q ⊕ e = q + e
                Qp, Qm = (Q[:, None, :] + E).reshape(-1, nv), (Q[:, None, :] - E).reshape(-1, nv)
            else:
                Qp = np.array([pin.integrate(model, q, e) for q in Q for e in E])
                Qm = np.array([pin.integrate(model, q, -e) for q in Q for e in E])
            J = self.jacobians_at(np.concatenate([Qp, Qm]))[:, rot]  # one batch for both sides
            dJ = (J[: len(Qp)] - J[len(Qp) :]) / (2 * step)
            dJ = dJ.reshape(N, nv, len(rot), nv)  # dJ[k, j, r, n] = ∂J[r, n]/∂q_j at node k
            dJv[:, rot, :] = np.einsum("kjrn,kn->krj", dJ, V)
            H += np.einsum("kr,kjrn->knj", W[:, rot], dJ)
        return dJv, 0.5 * (H + H.transpose(0, 2, 1))

    def jacobians_at(self, Q: np.ndarray) -> np.ndarray:
        """``∂y/∂q`` at every row of ``Q`` (n, nq): shape (n, ny, nv), in one compiled call
        where it is built (its RNEA terms at ``v = a = 0`` are discarded)."""
        n, nv = len(Q), self.nv
        JY = np.empty((n, self.ny, nv))
        spec = self.native_spec
        if spec is not None and native.available():
            zero = np.zeros((n, nv))
            DQ, DV, M = (np.empty((n, nv, nv)) for _ in range(3))
            Qc = np.ascontiguousarray(Q, dtype=float)
            native.evaluate_nodes(
                self.model,
                self.data,
                Qc,
                zero,
                zero,
                DQ,
                DV,
                M,
                np.empty((n, nv)),
                np.empty((n, self.ny)),
                JY,
                spec,
            )
        else:
            for k in range(n):
                JY[k] = self.output_and_jacobian(Q[k])[1]
        return JY

    def velocity_drift(self, q: np.ndarray, v: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """``J̇ v`` for the outputs (acceleration of ``y`` at ``qdd = 0``), shape (ny,)
        [m/s² or rad/s²]. Orientation rows: ``d/dt(Jlog3) ω + Jlog3 ω̇``, the first
        term by a central difference along ``v``."""
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.nv))
        pin.updateFramePlacements(self.model, self.data)
        out = []
        rot = []
        generic = []
        for o in self.outputs:
            if o.plain:
                acc = pin.getFrameClassicalAcceleration(
                    self.model, self.data, o.frame_id, pin.LOCAL_WORLD_ALIGNED
                )
                out.append(acc.linear[o.rows])
            elif o.relative_to is not None:  # d/dt(J) v by a central difference along v
                out.append(np.zeros(o.size))
                generic.append((len(out) - 1, o))
            else:
                E = o.reference_matrix.T @ self.data.oMf[o.frame_id].rotation
                om = pin.getFrameVelocity(self.model, self.data, o.frame_id, pin.LOCAL).angular
                al = pin.getFrameAcceleration(self.model, self.data, o.frame_id, pin.LOCAL).angular
                out.append((pin.Jlog3(E) @ al)[o.rows])
                rot.append((len(out) - 1, o, om.copy()))
        for idx, o, om in rot:
            jl = []
            for sgn in (1.0, -1.0):
                qs = pin.integrate(self.model, q, sgn * step * v)
                self.kinematics(qs)
                jl.append(pin.Jlog3(o.reference_matrix.T @ self.data.oMf[o.frame_id].rotation))
            out[idx] = out[idx] + (((jl[0] - jl[1]) / (2 * step)) @ om)[o.rows]
        for idx, o in generic:
            jv = []
            for sgn in (1.0, -1.0):
                pin.computeJointJacobians(self.model, self.data, pin.integrate(self.model, q, sgn * step * v))
                pin.updateFramePlacements(self.model, self.data)
                jv.append(self.jacobian(o) @ v)
            out[idx] = (jv[0] - jv[1]) / (2 * step)
        return np.concatenate(out) if out else np.zeros(0)

    def _native_setup(self) -> OutputSpec | None:
        if not self.outputs:
            return None
        kinds = {"position": 0, "orientation": 1}
        rel = [o.relative_id if o.relative_to is not None else -1 for o in self.outputs]
        outputs = np.array(
            [[o.frame_id, kinds[o.kind], r] for o, r in zip(self.outputs, rel, strict=True)], dtype=np.int64
        )
        refs = np.vstack([o.reference_matrix if o.kind == "orientation" else np.eye(3) for o in self.outputs])
        rows = np.array([[i, c] for i, o in enumerate(self.outputs) for c in o.rows], dtype=np.int64)
        return OutputSpec(outputs.ravel(), np.ascontiguousarray(refs, dtype=float), rows.ravel())

    def _fast_position_setup(self) -> tuple | None:
        """For outputs that are all world-frame positions: per output, the parent joint
        (index into a list of distinct joints), the frame's offset in that joint's frame
        and the velocity columns of the joint's support (``None`` otherwise)."""
        if not self.outputs or any(rows is None for _, _, rows in self.slots):
            return None
        joints: list[int] = []
        per_output = []
        for o, sl, rows in self.slots:
            frame = self.model.frames[o.frame_id]
            j = int(frame.parentJoint)
            if j not in joints:
                joints.append(j)
            support = _support_mask(self.model, j)
            per_output.append((joints.index(j), frame.placement.translation.copy(), support, sl, rows))
        return joints, per_output


def _support_mask(model: pin.Model, joint: int) -> np.ndarray:
    """Which velocity coordinates move ``joint``'s frame: those of the joints from the
    root to it, a boolean mask (nv,)."""
    mask = np.zeros(model.nv, dtype=bool)
    for j in model.supports[joint]:
        if j > 0:
            jm = model.joints[j]
            mask[jm.idx_v : jm.idx_v + jm.nv] = True
    return mask


def support_velocities(model: pin.Model, outputs: list[Output]) -> np.ndarray:
    """The velocity indices of the joints that move the outputs' frames (and the frames
    they are measured in), in the tree's order: the only columns of the output Jacobian
    that can be nonzero. On a machine cut open at its loops, the actuators of the other
    branches are not among them."""
    mask = np.zeros(model.nv, dtype=bool)
    for o in outputs:
        for fid in (o.frame_id, o.relative_id):
            if fid >= 0:
                mask |= _support_mask(model, int(model.frames[fid].parentJoint))
    return np.flatnonzero(mask)
