"""The multibody system: a URDF loaded into Pinocchio plus the system file.

The system file (``system.yaml``) says which joints are actuated (this builds the
input matrix ``A``), which are passive with their stiffness, damping and rest
position, the gravity vector, the plane of planar machines and the named outputs.

Everything here works per configuration; the transcription calls it node by node.
Units are SI: metres, radians, kilograms, newtons, seconds.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ffplanner import native
from ffplanner.config import load_yaml
from ffplanner.errors import ConfigError, UnknownNameError
from ffplanner.model.dynamics_hessian import dynamics_hessian
from ffplanner.model.output_kinematics import OutputKinematics
from ffplanner.model.spec import Output, PassiveJoint
from ffplanner.model.system_file import parse_system

_log = logging.getLogger(__name__)


class System:
    """A multibody system with actuated and passive (elastic) joints and named outputs.

    Args:
        model: the Pinocchio model (a copy is kept).
        actuated: names of actuated joints (one control each, in this order: ``u``).
        passive: passive joints with their spring-damper data.
        outputs: named outputs.
        gravity: gravity vector [m/s²] in the world frame, shape (3,).
        plane: ``"xy"`` etc. for planar machines, or ``None``.
        name: a label; source: the file it came from (for messages).
        urdf: path of the URDF, kept for visualization.
    """

    #: the transcription evaluates all nodes in one call (:meth:`evaluate_nodes`)
    batched_evaluation: ClassVar[bool] = True

    def __init__(
        self,
        model: pin.Model,
        actuated: list[str],
        passive: list[PassiveJoint],
        outputs: list[Output],
        gravity: np.ndarray | None = None,
        plane: str | None = None,
        name: str = "system",
        source: Any = None,
        urdf: str | None = None,
        package_dirs: list[str] | None = None,
        closures: list | None = None,
    ) -> None:
        self.model = model.copy()
        if gravity is not None:
            self.model.gravity.linear = np.asarray(gravity, dtype=float)
        self.data = self.model.createData()
        self._model0 = self.model.copy()  # gravity-free copy for mass-matrix derivatives
        self._model0.gravity.linear = np.zeros(3)
        self._data0 = self._model0.createData()
        self.name = name
        self.source = source
        self.urdf = urdf
        self.package_dirs = package_dirs or []
        self.locked: dict[str, float] = {}  # joints welded at a value (system file 'locked')
        self.plane = plane
        self.nq, self.nv = self.model.nq, self.model.nv
        self.is_euclidean = self.nq == self.nv
        joints = self.joint_names
        for j in actuated:
            if j not in joints:
                raise UnknownNameError("joint", j, joints, file=source, field="actuated")
        for p in passive:
            if p.name not in joints:
                raise UnknownNameError("joint", p.name, joints, file=source, field="passive")
        both = set(actuated) & {p.name for p in passive}
        if both:
            raise ConfigError(
                f"joint(s) {', '.join(sorted(both))} both actuated and passive", file=source, field="passive"
            )
        missing = [j for j in joints if j not in actuated and j not in {p.name for p in passive}]
        if missing:
            raise ConfigError(
                f"joint(s) {', '.join(missing)} are neither actuated nor passive",
                file=source,
                field="passive",
                expected="every movable joint listed in 'actuated' or 'passive'",
            )
        self.actuated = list(actuated)
        self.passive = list(passive)
        self.outputs = list(outputs)
        self.nu = len(self.actuated)
        self.ny = sum(o.size for o in self.outputs)
        self.closures = list(closures or [])  # ffplanner.model.closures.Closure
        self.nlam = sum(c.size for c in self.closures)
        # input matrix A (nv, nu) and spring-damper data in tangent coordinates
        self.A = np.zeros((self.nv, self.nu))
        for i, j in enumerate(self.actuated):
            jm = self.model.joints[self.model.getJointId(j)]
            if jm.nv != 1:
                raise ConfigError(
                    f"actuated joint '{j}' has {jm.nv} velocity coordinates; "
                    "only 1-DOF joints can be actuated",
                    file=source,
                    field="actuated",
                )
            self.A[jm.idx_v, i] = 1.0
        self.K = np.zeros(self.nv)
        self.D = np.zeros(self.nv)
        self.q_rest = pin.neutral(self.model)
        for p in self.passive:
            jm = self.model.joints[self.model.getJointId(p.name)]
            self.K[jm.idx_v : jm.idx_v + jm.nv] = p.stiffness
            self.D[jm.idx_v : jm.idx_v + jm.nv] = p.damping
            if jm.nq == jm.nv:
                self.q_rest[jm.idx_q : jm.idx_q + jm.nq] = p.rest
            elif jm.nq == 2 and jm.nv == 1:  # continuous joint: (cos, sin)
                self.q_rest[jm.idx_q : jm.idx_q + 2] = (math.cos(p.rest), math.sin(p.rest))
            elif p.rest != 0.0:  # free-flyer / planar: rest = neutral configuration
                raise ConfigError(
                    f"joint '{p.name}' has nq = {jm.nq}, nv = {jm.nv}: its rest is the neutral configuration",
                    file=source,
                    field=f"passive.{p.name}.rest",
                    expected="no 'rest' (or 0)",
                )
        #: velocity coordinates without inertia (the absolute formulation's joint
        #: coordinates); none here
        self.massless_v = np.zeros(0, dtype=int)
        self.passive_v = np.array(
            [self.model.joints[self.model.getJointId(p.name)].idx_v for p in self.passive], dtype=int
        )
        self.actuated_v = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_v for j in self.actuated], dtype=int
        )
        self._elastic = bool(np.any(self.K))
        self._diag = np.diag_indices(self.nv)
        self.kinematics = OutputKinematics(self.model, self.data, self.outputs)
        _log.debug("system %s: nq=%d nv=%d nu=%d ny=%d", name, self.nq, self.nv, self.nu, self.ny)

    # ------------------------------------------------------------------ names
    @property
    def joint_names(self) -> list[str]:
        """Movable joints in model order (universe and fixed joints excluded)."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames]

    @property
    def output_names(self) -> list[str]:
        return [o.name for o in self.outputs]

    def output_slice(self, name: str) -> slice:
        """Rows of ``y`` that belong to output ``name``."""
        start = 0
        for o in self.outputs:
            if o.name == name:
                return slice(start, start + o.size)
            start += o.size
        raise UnknownNameError("output", name, self.output_names)

    @property
    def coordinate_names(self) -> list[str]:
        """One name per velocity coordinate (joint name, with ``[i]`` for multi-DOF joints)."""
        names: list[str] = []
        for j in self.joint_names:
            nv = self.model.joints[self.model.getJointId(j)].nv
            names += [j] if nv == 1 else [f"{j}[{i}]" for i in range(nv)]
        return names

    def output_labels(self) -> list[str]:
        return [f"{o.name}.{c}" for o in self.outputs for c in o.components]

    # ------------------------------------------------------------- dynamics
    def elastic_displacement(self, q: np.ndarray) -> np.ndarray:
        """Tangent displacement from rest, ``difference(q_rest, q)``, shape (nv,)."""
        if self.is_euclidean:
            return q - self.q_rest
        return pin.difference(self.model, self.q_rest, q)

    def dynamics(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Residual ``M qdd + h + K (q - q_rest) + D v - A u`` [N or N m], shape (nv,)."""
        tau = pin.rnea(self.model, self.data, q, v, qdd)
        return tau + self.K * self.elastic_displacement(q) + self.D * v - self.A @ u

    def dynamics_derivatives(
        self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Analytic ``(∂r/∂q, ∂r/∂v, ∂r/∂qdd = M)``, each (nv, nv); ``∂r/∂u = -A``."""
        dq, dv, M = pin.computeRNEADerivatives(self.model, self.data, q, v, qdd)
        dq = dq.copy()
        dv = dv.copy()
        M = M.copy()
        if self._elastic:
            if self.is_euclidean:
                dq[np.diag_indices(self.nv)] += self.K
            else:
                Jd = pin.dDifference(self.model, self.q_rest, q, pin.ARG1)
                dq += self.K[:, None] * Jd
        dv[np.diag_indices(self.nv)] += self.D
        return dq, dv, M

    def evaluate_node(
        self,
        q: np.ndarray,
        v: np.ndarray,
        qdd: np.ndarray,
        u: np.ndarray,
        r: np.ndarray,
        dq: np.ndarray,
        dv: np.ndarray,
        M: np.ndarray,
        y: np.ndarray,
        Jy: np.ndarray,
    ) -> None:
        """Residual, its derivatives, the outputs and their Jacobian at one node, written
        into the given arrays (shapes (nv,), (nv, nv) ×3, (ny,), (ny, nv)).

        The fast path of the transcription: one ``computeRNEADerivatives`` (which also
        leaves ``τ`` in ``data.tau``) and one ``computeJointJacobians`` per node, no
        temporaries for the world-frame position outputs.
        """
        model, data = self.model, self.data
        dq[:], dv[:], M[:] = pin.computeRNEADerivatives(model, data, q, v, qdd)
        np.subtract(data.tau, self.A @ u, out=r)
        step = self.nv + 1
        if self._elastic:
            if self.is_euclidean:
                r += self.K * (q - self.q_rest)
                dq.reshape(-1)[::step] += self.K
            else:
                r += self.K * pin.difference(model, self.q_rest, q)
                dq += self.K[:, None] * pin.dDifference(model, self.q_rest, q, pin.ARG1)
        r += self.D * v
        dv.reshape(-1)[::step] += self.D
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        self.kinematics.fill(y, Jy)

    def evaluate_nodes(
        self,
        Q: np.ndarray,
        V: np.ndarray,
        QDD: np.ndarray,
        U: np.ndarray,
        R: np.ndarray,
        DQ: np.ndarray,
        DV: np.ndarray,
        M: np.ndarray,
        Y: np.ndarray,
        JY: np.ndarray,
    ) -> None:
        """:meth:`evaluate_node` for all nodes at once (arrays with a leading node axis):
        the Pinocchio passes node by node, the spring, damper and input terms vectorized
        over the nodes."""
        model, data = self.model, self.data
        spec = self.kinematics.native_spec
        if spec is not None and native.available() and _writable(DQ, DV, M, R, Y, JY):
            # the compiled loop: Pinocchio's passes and the outputs of all nodes in one call
            Qc, Vc, Ac = (np.ascontiguousarray(a, dtype=float) for a in (Q, V, QDD))
            native.evaluate_nodes(model, data, Qc, Vc, Ac, DQ, DV, M, R, Y, JY, spec)
            if not self.is_euclidean:
                self._lie_group_terms(Q, V, U, R, DQ, DV)
                return
        elif not self.is_euclidean:
            for k in range(len(Q)):
                self.evaluate_node(Q[k], V[k], QDD[k], U[k], R[k], DQ[k], DV[k], M[k], Y[k], JY[k])
            return
        elif self.kinematics.fast_positions is not None:
            # positions only: computeRNEADerivatives fills data.J (world frame) and data.oMi;
            # the frame positions and Jacobians follow vectorized over the nodes
            joints, per_output = self.kinematics.fast_positions
            N = len(Q)
            Jw = np.empty((N, 6, self.nv))
            T = np.empty((N, len(joints), 4, 4))
            oMi, rnea_d = data.oMi, pin.computeRNEADerivatives
            for k in range(N):
                DQ[k], DV[k], M[k] = rnea_d(model, data, Q[k], V[k], QDD[k])
                R[k] = data.tau
                Jw[k] = data.J
                for i, j in enumerate(joints):
                    T[k, i] = oMi[j].homogeneous
            for i, offset, support, sl, rows in per_output:
                p = T[:, i, :3, :3] @ offset + T[:, i, :3, 3]  # (N, 3)
                # LOCAL_WORLD_ALIGNED linear part: v_f = v_o + ω × p_f
                w = Jw[:, 3:, :]
                Jl = Jw[:, :3, :].copy()
                Jl[:, 0] += w[:, 1] * p[:, 2, None] - w[:, 2] * p[:, 1, None]
                Jl[:, 1] += w[:, 2] * p[:, 0, None] - w[:, 0] * p[:, 2, None]
                Jl[:, 2] += w[:, 0] * p[:, 1, None] - w[:, 1] * p[:, 0, None]
                Jl[:, :, ~support] = 0.0
                Y[:, sl] = p[:, rows]
                JY[:, sl] = Jl[:, rows]
        else:
            jacs, frames, fill = pin.computeJointJacobians, pin.updateFramePlacements, self.kinematics.fill
            rnea_d = pin.computeRNEADerivatives
            for k in range(len(Q)):
                q = Q[k]
                DQ[k], DV[k], M[k] = rnea_d(model, data, q, V[k], QDD[k])
                R[k] = data.tau
                jacs(model, data, q)
                frames(model, data)
                fill(Y[k], JY[k])
        R -= U @ self.A.T
        R += self.D * V
        if self._elastic:
            R += self.K * (Q - self.q_rest)
            DQ[:, self._diag[0], self._diag[1]] += self.K
        DV[:, self._diag[0], self._diag[1]] += self.D

    def _lie_group_terms(self, Q, V, U, R, DQ, DV) -> None:
        """The input, damper and spring terms of :meth:`evaluate_nodes` on a Lie group
        (``R`` holding the torques of the Pinocchio pass): the springs' displacement is
        ``difference(q_rest, q)``, per node."""
        R -= U @ self.A.T
        R += self.D * V
        DV[:, self._diag[0], self._diag[1]] += self.D
        if self._elastic:
            model, rest = self.model, self.q_rest
            for k in range(len(Q)):
                R[k] += self.K * pin.difference(model, rest, Q[k])
                DQ[k] += self.K[:, None] * pin.dDifference(model, rest, Q[k], pin.ARG1)

    def dynamics_gradient(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """``∂(μᵀ r)/∂(q, v, qdd)`` stacked, shape (3 nv,)."""
        dq, dv, M = self.dynamics_derivatives(q, v, qdd)
        return np.concatenate([dq.T @ mu, dv.T @ mu, M @ mu])

    def dynamics_hessian(
        self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray, step: float = 1e-6
    ) -> np.ndarray:
        """Second derivative of ``μᵀ r(q, v, qdd)`` over ``(q, v, qdd)``, shape (3 nv, 3 nv)
        (the blocks: :func:`ffplanner.model.dynamics_hessian.dynamics_hessian`).

        On a vector space the springs and dampers add ``K`` and ``D`` to the first
        derivatives, constants that drop out of the differences, so the gradient there is
        a bare ``computeRNEADerivatives`` (the exact Hessian's evaluation on the elastic
        chains was mostly the copies and sums of :meth:`dynamics_derivatives`); on a Lie
        group the spring's ``dDifference`` has a second derivative of its own."""
        if self.is_euclidean:
            model, data, rd = self.model, self.data, pin.computeRNEADerivatives

            def gradient(qs: np.ndarray) -> np.ndarray:
                dq, dv, _ = rd(model, data, qs, v, qdd)
                return np.concatenate([dq.T @ mu, dv.T @ mu])

            return dynamics_hessian(self._model0, self._data0, q, mu, gradient, np.add, step)
        return dynamics_hessian(
            self._model0,
            self._data0,
            q,
            mu,
            lambda qs: self._qv_gradient(qs, v, qdd, mu),
            lambda qs, e: pin.integrate(self.model, qs, e),
            step,
        )

    def _qv_gradient(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray) -> np.ndarray:
        dq, dv, _ = self.dynamics_derivatives(q, v, qdd)
        return np.concatenate([dq.T @ mu, dv.T @ mu])

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Generalized force needed for ``qdd`` including springs and dampers, shape (nv,)."""
        return self.dynamics(q, v, qdd, np.zeros(self.nu))

    # -------------------------------------------------------------- outputs
    def output(self, q: np.ndarray) -> np.ndarray:
        """Output vector ``y(q)`` [m for positions, rad for orientations], shape (ny,)."""
        return self.kinematics.output(q)

    def output_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``∂y/∂q`` in tangent coordinates, shape (ny, nv)."""
        return self.kinematics.output_and_jacobian(q)[1]

    def output_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y(q)`` and ``∂y/∂q`` (ny, nv) from one kinematics pass."""
        return self.kinematics.output_and_jacobian(q)

    def output_hessian(self, q: np.ndarray, w: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """``Σ_i w_i ∂²y_i/∂q²``, shape (nv, nv) (:meth:`output_second_derivatives`)."""
        return self.kinematics.second_derivatives(q, np.zeros(self.nv), w, step)[1]

    def output_second_derivatives(
        self, q: np.ndarray, v: np.ndarray, w: np.ndarray, step: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """``∂(J_y(q) v)/∂q`` (ny, nv) and ``Σ_i w_i ∂²y_i/∂q²`` (nv, nv)
        (:meth:`ffplanner.model.output_kinematics.OutputKinematics.second_derivatives`)."""
        return self.kinematics.second_derivatives(q, v, w, step)

    def output_second_derivatives_all(self, Q, V, W) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`output_second_derivatives` of every node: (N, ny, nv), (N, nv, nv)."""
        return self.kinematics.second_derivatives_all(Q, V, W)

    def output_hessians_all(self, Q, W) -> np.ndarray:
        """:meth:`output_hessian` of every node, (N, nv, nv)."""
        return self.kinematics.second_derivatives_all(Q, np.zeros((len(Q), self.nv)), W)[1]

    def frame_velocity_drift(self, q: np.ndarray, v: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """``J̇ v`` for the outputs (acceleration of ``y`` at ``qdd = 0``), shape (ny,)
        [m/s² or rad/s²]."""
        return self.kinematics.velocity_drift(q, v, step)

    def initial_guess(self, nlp: Any, seed: dict[str, float] | None) -> None:
        """A formulation's own initial guess; ``None``: the quasi-static guess of
        :func:`ffplanner.transcription.guess.rigid_guess` applies."""
        return None

    def replace(self, **changes: Any) -> System:
        """A copy with some of the constructor's arguments changed (``actuated``,
        ``passive``, ``outputs``, ``name``, ...); locked joints are kept."""
        args: dict[str, Any] = {
            "model": self.model,
            "actuated": list(self.actuated),
            "passive": list(self.passive),
            "outputs": list(self.outputs),
            "gravity": np.array(self.model.gravity.linear),
            "plane": self.plane,
            "name": self.name,
            "source": self.source,
            "urdf": self.urdf,
            "package_dirs": list(self.package_dirs),
            "closures": list(self.closures),
        }
        system = System(**{**args, **changes})  # an unknown name is a TypeError there
        system.locked = dict(self.locked)
        return system

    def with_actuated(self, joints: list[str]) -> System:
        """A copy where ``joints`` (passive here) are actuated too; their springs stay."""
        extra = [p for p in self.passive if p.name in joints]
        system = self.replace(
            actuated=self.actuated + [p.name for p in extra],
            passive=[p for p in self.passive if p.name not in joints],
            name=self.name + "+actuated",
        )
        for p in extra:
            jm = system.model.joints[system.model.getJointId(p.name)]
            system.K[jm.idx_v] = p.stiffness
            system.D[jm.idx_v] = p.damping
        system._elastic = bool(np.any(system.K))
        return system

    # ---------------------------------------------------------------- loading
    @classmethod
    def from_file(cls, path: str | Path) -> System:
        """Load ``system.yaml`` (and the URDF it names, relative to the file)."""
        path = Path(path)
        return cls.from_dict(load_yaml(path), path)

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: str | Path) -> System:
        """Build from the content of a system file; relative paths are resolved against
        ``path``'s folder and errors name ``path``."""
        spec = parse_system(data, path)
        system = cls(
            spec.model,
            spec.actuated,
            spec.passive,
            spec.outputs,
            gravity=spec.gravity,
            plane=spec.plane,
            name=spec.name,
            source=spec.source,
            urdf=spec.urdf,
            package_dirs=spec.package_dirs,
            closures=spec.closures,
        )
        system.locked = dict(spec.locked)
        return system

    # ------------------------------------------------------------ closures
    def closure(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Loop-closure residual ``Φ(q)`` (m,) and ``B = ∂Φ/∂q`` (m, nv)."""
        from ffplanner.model.closures import evaluate

        return evaluate(self, q)

    def closure_force_derivative(self, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``∂(Bᵀλ)/∂q`` (nv, nv)."""
        from ffplanner.model.closures import force_derivative

        return force_derivative(self, q, lam)


def _writable(*arrays: np.ndarray) -> bool:
    """Whether the compiled node loop can write into ``arrays`` in place (C-contiguous
    float64); otherwise the Python loop fills them."""
    return all(a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable for a in arrays)
