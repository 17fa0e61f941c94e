"""The dynamics rows, Eq. (12), with the loop closures, Eq. (2): the node evaluation
that Pinocchio does (residual, derivatives and outputs in one pass per node), their
rows ``M qdd + h + K (q − q_rest) + D v − A u + Bᵀ λ = 0``, ``Φ(q_k) = 0`` and the
consistent DAE start ``B(q_1) v_1 = 0``."""

from __future__ import annotations

import numpy as np

from ffplanner.transcription.data import NLPData
from ffplanner.transcription.layout import NodeLayout, RowLayout
from ffplanner.transcription.pattern import Pattern


class DynamicsRows:
    """Rows ``dyn`` (N × nv), ``clos`` (N × m) and ``start_clos`` (m) of the NLP."""

    def __init__(self, system, layout: NodeLayout, rows: RowLayout, stabilized: bool) -> None:
        self.system = system
        self.layout = layout
        self.rows = rows
        self.stabilized = stabilized
        # the System's batch evaluation: Pinocchio node by node, springs, dampers and
        # inputs vectorized (the absolute formulation goes node by node)
        self.batch = system.batched_evaluation

    def pattern(self, P: Pattern, const: dict[str, np.ndarray]) -> None:
        """Add the blocks' Jacobian entries to ``P`` and their constant values to ``const``."""
        L, sys_ = self.layout, self.system
        nv, N = L.nv, L.N
        rd = self.rows.rows("dyn")  # (N, nv)
        for name, blk in (("dyn_q", "q"), ("dyn_v", "v"), ("dyn_qdd", "qdd")):
            P.add(name, rd[:, :, None], L.cols(blk, nv)[:, None, :])
        Ai, Aj = np.nonzero(sys_.A)
        if len(Ai):
            P.add("dyn_u", rd[:, Ai], L.cols("u")[:, Aj])
            const["dyn_u"] = np.tile(-sys_.A[Ai, Aj], N)
        if L.m:
            P.add("dyn_lam", rd[:, :, None], L.cols("lam")[:, None, :])
            rc = self.rows.rows("clos")
            P.add("clos_q", rc[:, :, None], L.cols("q", nv)[:, None, :])
            if "start_clos" in self.rows:
                r0 = self.rows.rows("start_clos")
                P.add("start_clos_v", r0[:, None], L.cols("v")[0][None, :])
                P.add("start_clos_q", r0[:, None], L.cols("q", nv)[0][None, :])

    def evaluate(self, z: dict[str, np.ndarray], data: NLPData, jacobian: bool) -> None:
        """The node evaluation: ``data.R`` (with ``Bᵀ λ``), the outputs ``Y`` (and ``Jy``
        when the Jacobian or the stabilized rows need it), the closures, and with
        ``jacobian`` the derivatives ``dq, dv, M``."""
        sys_ = self.system
        N = self.layout.N
        m = self.layout.m
        R, Y, Jy, dq, dv, M = data.R, data.Y, data.Jy, data.dq, data.dv, data.M
        if self.batch:
            sys_.evaluate_nodes(z["q"], z["v"], z["qdd"], z["u"], R, dq, dv, M, Y, Jy)
        need_jy = jacobian or self.stabilized
        for k in range(N) if (m or not self.batch) else ():
            qk, vk, ak = z["q"][k], z["v"][k], z["qdd"][k]
            if not self.batch:
                R[k] = sys_.dynamics(qk, vk, ak, z["u"][k])
                if need_jy:
                    Y[k], Jy[k] = sys_.output_and_jacobian(qk)
                else:
                    Y[k] = sys_.output(qk)
                if jacobian:
                    dq[k], dv[k], M[k] = sys_.dynamics_derivatives(qk, vk, ak)
            if m:  # + Bᵀ λ in the dynamics, Eq. (1)
                data.PHI[k], Bk = sys_.closure(qk)
                data.BT[k] = Bk.T
                R[k] += data.BT[k] @ z["lam"][k]
                if jacobian:
                    dq[k] += sys_.closure_force_derivative(qk, z["lam"][k])

    def residual(self, z: dict[str, np.ndarray], data: NLPData, c: np.ndarray) -> None:
        """Write the rows' residuals into ``c``."""
        row = self.rows.slices
        c[row["dyn"]] = data.R.ravel()
        if self.layout.m:
            c[row["clos"]] = data.PHI.ravel()
            if "start_clos" in row:
                c[row["start_clos"]] = data.BT[0].T @ z["v"][0]

    def jacobian(self, z: dict[str, np.ndarray], data: NLPData, P: Pattern) -> None:
        """Write the rows' Jacobian values into ``data.jac``."""
        J, s = data.jac, P.slices
        J[s["dyn_q"]] = data.dq.ravel()
        J[s["dyn_v"]] = data.dv.ravel()
        J[s["dyn_qdd"]] = data.M.ravel()
        m = self.layout.m
        if m:
            BT = data.BT
            J[s["dyn_lam"]] = BT.ravel()
            J[s["clos_q"]] = BT.transpose(0, 2, 1).ravel()
            if "start_clos" in self.rows:
                # ∂(B v)/∂q: row i is (∇²Φ_i v)ᵀ
                q0, v0 = z["q"][0], z["v"][0]
                eye = np.eye(m)
                dBv = np.array([self.system.closure_force_derivative(q0, eye[i]) @ v0 for i in range(m)])
                J[s["start_clos_v"]] = BT[0].T.ravel()
                J[s["start_clos_q"]] = dBv.ravel()

    def curvature(self, z: dict[str, np.ndarray], mu: np.ndarray) -> np.ndarray:
        """``∇²(μ_kᵀ r_k)`` over ``(q, v, qdd)`` of every node, shape (N, 3 nv, 3 nv)."""
        nv = self.layout.nv
        B = np.empty((self.layout.N, 3 * nv, 3 * nv))
        for k in range(self.layout.N):
            B[k] = self.system.dynamics_hessian(z["q"][k], z["v"][k], z["qdd"][k], mu[k])
        return B
