"""The objective, Eq. (11): ``J = Σ_{k<N} h_k (Σ w_q e² + Σ w_u u²)`` of the task's
terms, plus the well-posedness terms ``ε Σ h ‖u‖²``, ``ε_a Σ h ‖qdd‖²`` (on massless
coordinates at least ``ε``) and ``ε_λ Σ h ‖λ‖²`` on closure multipliers; its gradient
and its Hessian (diagonal: the Gauss–Newton model, and the objective part of the exact
one)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner.transcription.layout import NodeLayout
from ffplanner.transcription.pattern import Pattern


class Cost:
    """The objective of the NLP.

    Args:
        system: the model (``q_rest``, ``elastic_displacement``).
        objectives: the task's terms (each with ``weights(system)`` and
            ``references(system)``).
        hk: the step of every interval [s]; eps_u, eps_lam: the regularization weights.
        massless: velocity coordinates without inertia (regularized in ``qdd`` by at
            least ``eps_u``).
        eps_a: the acceleration regularization ``ε_a`` on every coordinate.
    """

    def __init__(
        self,
        system,
        objectives,
        layout: NodeLayout,
        hk: np.ndarray,
        eps_u: float,
        eps_lam: float,
        massless: np.ndarray,
        eps_a: float = 0.0,
    ) -> None:
        self.system = system
        self.layout = layout
        nv, nu = layout.nv, layout.nu
        wq, wu = np.zeros(nv), np.zeros(nu)
        # the configuration the q terms measure from: q_rest, except where a term gives
        # its own reference (a posture)
        self.q_ref = np.array(system.q_rest, dtype=float)
        for term in objectives:
            for block, idx, w in term.weights(system):
                (wq if block == "q" else wu)[idx] += w
            for joint, value in term.references(system).items():
                self.q_ref[system.model.joints[system.model.getJointId(joint)].idx_q] = value
        self.wq, self.wu = wq, wu
        self._ref_is_rest = bool(np.array_equal(self.q_ref, system.q_rest))
        # Eq. (11): Σ_{k=1}^{N-1} h_k L(x_k) (each node weighted by the interval it starts)
        self.node_weight = np.append(hk, 0.0)
        # weight of node k in the regularization sums ε Σ h ‖·‖²: its interval's step,
        # the last node that of the last interval
        self.reg_weight = np.append(hk, hk[-1])
        self.eps_u, self.eps_lam = eps_u, eps_lam
        self._u_weights: dict[bool, np.ndarray] = {}
        # ε Σ h qdd²: coordinates without inertia have generalized-α modes nothing else
        # sees, and on lightly damped elastic chains the free initial and final states
        # along the fast zero-dynamics modes are nearly flat for the objective
        # (docs/solver.md): their accelerations are what gives them curvature
        eps_qdd = np.full(layout.nv, float(eps_a))
        eps_qdd[massless] = np.maximum(eps_qdd[massless], eps_u)
        self.qdd_reg = np.flatnonzero(eps_qdd > 0)  # the regularized qdd coordinates
        self.eps_qdd = eps_qdd[self.qdd_reg]

    def displacement(self, q: np.ndarray) -> np.ndarray:
        """``e = q ⊖ q_ref`` of every node (N, nv): the elastic displacement, and for
        posture terms the distance from their reference."""
        if self.layout.euclidean:
            return q - self.q_ref
        if self._ref_is_rest:
            return np.array([self.system.elastic_displacement(qk) for qk in q])
        return np.array([pin.difference(self.system.model, self.q_ref, qk) for qk in q])

    def u_weights(self, regularized: bool = True) -> np.ndarray:
        """Weights of ``u²`` per node (N, nu): the objective's, on nodes ``k < N`` (Eq. 11),
        plus the regularization ``ε h`` on every node (``u_N`` included, so no control
        is left without curvature)."""
        W = self._u_weights.get(regularized)
        if W is None:  # constant: made once each (read-only)
            W = self.node_weight[:, None] * self.wu[None, :]
            if regularized:
                W = W + self.reg_weight[:, None] * self.eps_u
            W.flags.writeable = False
            self._u_weights[regularized] = W
        return W

    def value(self, z: dict[str, np.ndarray], regularized: bool = True) -> float:
        """``J`` [+ the regularization terms when ``regularized``]. Terms without weight
        or unknowns are skipped (the SQP calls this about ten times per solve, and on
        most tasks only the controls are weighted)."""
        # the terms summed as (q + u) + (λ + qdd): a skipped term is an exact zero, so the
        # value is the full sum's to the last bit
        q_term: float | np.ndarray = 0.0
        if self.wq.any():
            e = self.displacement(z["q"])
            q_term = self.node_weight @ ((e**2) @ self.wq)
        J = float(q_term + np.sum(self.u_weights(regularized) * z["u"] ** 2))
        lam_term = qdd_term = 0.0
        if regularized:
            w = self.reg_weight
            if z["lam"].size:
                lam_term = self.eps_lam * float(w @ np.sum(z["lam"] ** 2, axis=1))
            if len(self.qdd_reg):
                qdd_term = float(w @ (z["qdd"][:, self.qdd_reg] ** 2 @ self.eps_qdd))
        return J + (lam_term + qdd_term) if regularized else J + 0.0

    def gradient(self, z: dict[str, np.ndarray]) -> np.ndarray:
        """``∇f`` over the tangent unknowns, flat (n,)."""
        L = self.layout
        off = L.off
        G = np.zeros((L.N, L.nx))
        if self.wq.any():
            G[:, : L.nv] = 2 * self.node_weight[:, None] * self.wq[None, :] * self.displacement(z["q"])
        G[:, off["u"] : off["ggl"]] = 2 * self.u_weights() * z["u"]
        if len(self.qdd_reg):  # ε_a Σ h qdd²
            G[:, off["qdd"] + self.qdd_reg] = (
                2 * self.reg_weight[:, None] * self.eps_qdd * z["qdd"][:, self.qdd_reg]
            )
        if L.m:  # ε Σ h ‖λ‖²: the multipliers' spurious modes get curvature too
            G[:, off["lam"] : off["u"]] = 2 * self.reg_weight[:, None] * self.eps_lam * z["lam"]
        return G.ravel()

    def q_curvature(self) -> np.ndarray:
        """The objective's ``∂²f/∂q²`` diagonal per node (N, nv)."""
        return 2 * self.node_weight[:, None] * self.wq[None, :]

    def qdd_curvature(self) -> np.ndarray:
        """The regularization's ``∂²f/∂qdd²`` on the coordinates :attr:`qdd_reg`
        (N, len(qdd_reg))."""
        return 2 * self.reg_weight[:, None] * self.eps_qdd[None, :]

    def add_diagonal(self, P: Pattern, exact: bool) -> None:
        """The Hessian's diagonal blocks other than ``q`` (``u``, the regularized ``qdd``
        unless the exact model's node block holds them, ``λ``)."""
        L = self.layout
        P.add("u", L.cols("u"), L.cols("u"))
        if len(self.qdd_reg) and not exact:
            c = L.cols("qdd")[:, self.qdd_reg]
            P.add("qdd_reg", c, c)
        if L.m:
            P.add("lam", L.cols("lam"), L.cols("lam"))

    def fill_diagonal(self, P: Pattern, values: np.ndarray) -> None:
        """Write the values of the blocks of :meth:`add_diagonal`."""
        values[P.slices["u"]] = (2 * self.u_weights()).ravel()
        if "qdd_reg" in P.slices:
            values[P.slices["qdd_reg"]] = self.qdd_curvature().ravel()
        if self.layout.m:
            values[P.slices["lam"]] = (
                2 * self.reg_weight[:, None] * self.eps_lam * np.ones(self.layout.m)
            ).ravel()
