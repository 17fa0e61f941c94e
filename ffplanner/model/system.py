"""The multibody system: a URDF loaded into Pinocchio plus the system file.

The system file (``system.yaml``) says which joints are actuated (this builds the
input matrix ``A``), which are passive with their stiffness, damping and rest
position, the gravity vector, the plane of planar machines and the named outputs.

Everything here works per configuration; the transcription calls it node by node.
Units are SI: metres, radians, kilograms, newtons, seconds.
"""

from __future__ import annotations

import functools
import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ffplanner.config import Section, load_yaml
from ffplanner.errors import ConfigError, ModelError, UnknownNameError
from ffplanner.model import model_check, robots

_log = logging.getLogger(__name__)

_AXES = {"x": 0, "y": 1, "z": 2}
_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


@dataclass(frozen=True)
class Output:
    """A named output of a frame: components ``x``/``y``/``z`` of its origin in the world
    (``kind="position"``, [m]) or of its orientation error ``log3(R_refᵀ R)``
    (``kind="orientation"``, rotation vector [rad] in the reference frame ``R_ref``).

    Attributes:
        name: output name used by the task's paths.
        frame: Pinocchio frame name; frame_id its index.
        components: axes selected, e.g. ``("x", "y")``.
        kind: ``"position"`` or ``"orientation"``.
        reference: ``R_ref`` row-major (9 numbers) for orientation outputs.
        relative_to: another frame (``relative_id`` its index): the position
            ``R_rᵀ (p_f − p_r)`` in that frame, or the orientation ``log3(R_refᵀ R_rᵀ R_f)``.
    """

    name: str
    frame: str
    frame_id: int
    components: tuple[str, ...]
    kind: str = "position"
    reference: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    relative_to: str | None = None
    relative_id: int = -1

    @property
    def plain(self) -> bool:
        """A world-frame position (Pinocchio's kinematic Hessians and classical
        accelerations apply directly)."""
        return self.kind == "position" and self.relative_to is None

    @property
    def reference_matrix(self) -> np.ndarray:
        """``R_ref`` (3, 3) of an orientation output (row-major ``reference``)."""
        return np.asarray(self.reference, dtype=float).reshape(3, 3)

    @property
    def size(self) -> int:
        return len(self.components)

    @functools.cached_property
    def rows(self) -> list[int]:
        return [_AXES[c] for c in self.components]


@dataclass(frozen=True)
class PassiveJoint:
    """An unactuated joint with a parallel spring-damper (``c`` [N m/rad or N/m],
    ``d`` [N m s/rad or N s/m], rest position ``rest`` [rad or m])."""

    name: str
    stiffness: float = 0.0
    damping: float = 0.0
    rest: float = 0.0


def _validate_urdf(path: Path) -> None:
    """Check the URDF before Pinocchio sees it, so a bad file gets a clear message."""
    if not path.is_file():
        raise ModelError("URDF file not found", file=path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"malformed URDF (XML error: {exc})", file=path) from None
    if root.tag != "robot":
        raise ModelError(f"not a URDF: the root element is <{root.tag}>, expected <robot>", file=path)
    links = {link.get("name") for link in root.findall("link")}
    if not links:
        raise ModelError("malformed URDF: no <link> element", file=path)
    for joint in root.findall("joint"):
        name = joint.get("name")
        jtype = joint.get("type")
        if jtype not in ("fixed", "revolute", "continuous", "prismatic", "floating", "planar"):
            raise ModelError(f"malformed URDF: joint '{name}' has type '{jtype}'", file=path)
        for tag in ("parent", "child"):
            el = joint.find(tag)
            if el is None or el.get("link") not in links:
                raise ModelError(
                    f"malformed URDF: joint '{name}' has no valid <{tag} link=...> "
                    f"(links: {', '.join(sorted(n for n in links if n))})",
                    file=path,
                )
    try:
        import yourdfpy

        yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises many types on bad input
        raise ModelError(f"malformed URDF: {type(exc).__name__}: {exc}", file=path) from None


#: root joints a system file may put under the URDF's root link (``base:``)
BASES = ("fixed", "free-flyer", "planar")


def _build_model(urdf: Path, package_dirs: list[str] | None = None, base: str = "fixed") -> pin.Model:
    """The Pinocchio model of ``urdf``; ``base`` adds a root joint named ``base``:
    ``"free-flyer"`` (nq = 7, nv = 6: position + unit quaternion) or ``"planar"``
    (nq = 4, nv = 3: x, y, cos θ, sin θ, in the x-y plane)."""
    if urdf.is_file():  # physics first: urdfdom reads mass="nan" as 0 and goes on
        model_check.check_urdf(urdf)
    _validate_urdf(urdf)
    try:
        if base == "fixed":
            model = pin.buildModelFromUrdf(str(urdf))
        else:
            root = pin.JointModelFreeFlyer() if base == "free-flyer" else pin.JointModelPlanar()
            model = pin.buildModelFromUrdf(str(urdf), root, "base")
    except Exception as exc:
        raise ModelError(f"Pinocchio cannot build the model: {exc}", file=urdf) from None
    model_check.check_model(model, urdf)
    return model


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
        self.passive_v = np.array(
            [self.model.joints[self.model.getJointId(p.name)].idx_v for p in self.passive], dtype=int
        )
        self.actuated_v = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_v for j in self.actuated], dtype=int
        )
        self._elastic = bool(np.any(self.K))
        self._diag = np.diag_indices(self.nv)
        # (output, rows of y, translation rows or None) for the fused node evaluation
        self._output_slots, i = [], 0
        for o in self.outputs:
            self._output_slots.append((o, slice(i, i + o.size), np.array(o.rows) if o.plain else None))
            i += o.size
        self._fast_outputs = self._fast_output_setup()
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
        for o, sl, rows in self._output_slots:
            if rows is not None:  # world-frame position: straight from Pinocchio
                y[sl] = data.oMf[o.frame_id].translation[rows]
                Jy[sl] = pin.getFrameJacobian(model, data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)[rows]
            else:
                y[sl] = self._out_value(o)
                Jy[sl] = self._out_jacobian(o)

    def _fast_output_setup(self) -> tuple | None:
        """For outputs that are all world-frame positions: per output, the parent joint
        (index into a list of distinct joints), the frame's offset in that joint's frame
        and the velocity columns of the joint's support (``None`` otherwise)."""
        if not self.outputs or any(rows is None for _, _, rows in self._output_slots):
            return None
        joints: list[int] = []
        per_output = []
        for o, sl, rows in self._output_slots:
            frame = self.model.frames[o.frame_id]
            j = int(frame.parentJoint)
            if j not in joints:
                joints.append(j)
            support = np.zeros(self.nv, dtype=bool)
            for sj in self.model.supports[j]:
                if sj > 0:
                    jm = self.model.joints[sj]
                    support[jm.idx_v : jm.idx_v + jm.nv] = True
            per_output.append((joints.index(j), frame.placement.translation.copy(), support, sl, rows))
        return joints, per_output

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
        if not self.is_euclidean:
            for k in range(len(Q)):
                self.evaluate_node(Q[k], V[k], QDD[k], U[k], R[k], DQ[k], DV[k], M[k], Y[k], JY[k])
            return
        model, data = self.model, self.data
        rnea_d = pin.computeRNEADerivatives
        if self._fast_outputs is not None:
            # positions only: computeRNEADerivatives fills data.J (world frame) and data.oMi;
            # the frame positions and Jacobians follow vectorized over the nodes
            joints, per_output = self._fast_outputs
            N = len(Q)
            Jw = np.empty((N, 6, self.nv))
            T = np.empty((N, len(joints), 4, 4))
            oMi = data.oMi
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
            jacs, frames, get_j = (pin.computeJointJacobians, pin.updateFramePlacements, pin.getFrameJacobian)
            lwa = pin.LOCAL_WORLD_ALIGNED
            slots = self._output_slots
            for k in range(len(Q)):
                q = Q[k]
                DQ[k], DV[k], M[k] = rnea_d(model, data, q, V[k], QDD[k])
                R[k] = data.tau
                jacs(model, data, q)
                frames(model, data)
                for o, sl, rows in slots:
                    if rows is not None:
                        Y[k, sl] = data.oMf[o.frame_id].translation[rows]
                        JY[k, sl] = get_j(model, data, o.frame_id, lwa)[rows]
                    else:
                        Y[k, sl] = self._out_value(o)
                        JY[k, sl] = self._out_jacobian(o)
        R -= U @ self.A.T
        R += self.D * V
        if self._elastic:
            R += self.K * (Q - self.q_rest)
            DQ[:, self._diag[0], self._diag[1]] += self.K
        DV[:, self._diag[0], self._diag[1]] += self.D

    def dynamics_gradient(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """``∂(μᵀ r)/∂(q, v, qdd)`` stacked, shape (3 nv,)."""
        dq, dv, M = self.dynamics_derivatives(q, v, qdd)
        return np.concatenate([dq.T @ mu, dv.T @ mu, M @ mu])

    def dynamics_hessian(
        self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray, step: float = 1e-6
    ) -> np.ndarray:
        """Second derivative of ``μᵀ r(q, v, qdd)`` over ``(q, v, qdd)``, shape (3 nv, 3 nv).

        Exact blocks: ``qdd``-``qdd`` is zero (r is linear in qdd); ``qdd``-``q`` is
        ``∂(M μ)/∂q``, the RNEA derivative at ``(q, 0, μ)`` without gravity; ``v``-``v``
        comes by polarization of the (quadratic in v) velocity derivative.
        ``q``-``q`` and ``q``-``v`` are central differences of the analytic gradient
        along each tangent direction (Pinocchio exposes no second-order RNEA
        derivative in Python).
        """
        nv = self.nv
        H = np.zeros((3 * nv, 3 * nv))
        # qdd-q block: d(M mu)/dq
        dMmu = pin.computeRNEADerivatives(self._model0, self._data0, q, np.zeros(nv), mu)[0]
        H[2 * nv :, :nv] = dMmu
        H[:nv, 2 * nv :] = dMmu.T
        # v-v block: dtau_dv(q, v) is linear in v
        zero = np.zeros(nv)
        for j in range(nv):
            e = zero.copy()
            e[j] = 1.0
            dv_e = pin.computeRNEADerivatives(self._model0, self._data0, q, e, zero)[1]
            H[nv : 2 * nv, nv + j] = dv_e.T @ mu
        # q-q and v-q blocks: central differences of the analytic (q, v) gradient
        for j in range(nv):
            e = zero.copy()
            e[j] = step
            qp = pin.integrate(self.model, q, e)
            qm = pin.integrate(self.model, q, -e)
            gp = self._qv_gradient(qp, v, qdd, mu)
            gm = self._qv_gradient(qm, v, qdd, mu)
            col = (gp - gm) / (2 * step)
            H[: 2 * nv, j] = col
        H[:nv, nv : 2 * nv] = H[nv : 2 * nv, :nv].T
        H[:nv, :nv] = 0.5 * (H[:nv, :nv] + H[:nv, :nv].T)
        return H

    def _qv_gradient(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray, mu: np.ndarray) -> np.ndarray:
        dq, dv, _ = self.dynamics_derivatives(q, v, qdd)
        return np.concatenate([dq.T @ mu, dv.T @ mu])

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Generalized force needed for ``qdd`` including springs and dampers, shape (nv,)."""
        return self.dynamics(q, v, qdd, np.zeros(self.nu))

    # -------------------------------------------------------------- outputs
    def _kinematics(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _out_value(self, o: Output) -> np.ndarray:
        """One output's value from ``data.oMf`` (kinematics done)."""
        M = self.data.oMf[o.frame_id]
        if o.relative_to is not None:
            M = self.data.oMf[o.relative_id].actInv(M)
        if o.kind == "position":
            return M.translation[o.rows]
        return pin.log3(o.reference_matrix.T @ M.rotation)[o.rows]

    def _out_jacobian(self, o: Output) -> np.ndarray:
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
        self._kinematics(q)
        return np.concatenate([self._out_value(o) for o in self.outputs]) if self.outputs else np.zeros(0)

    def output_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``∂y/∂q`` in tangent coordinates, shape (ny, nv)."""
        return self.output_and_jacobian(q)[1]

    def output_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y(q)`` and ``∂y/∂q`` (ny, nv) from one kinematics pass."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        y = np.empty(self.ny)
        J = np.empty((self.ny, self.nv))
        model, data = self.model, self.data
        for o, sl, rows in self._output_slots:
            if rows is not None:
                y[sl] = data.oMf[o.frame_id].translation[rows]
                J[sl] = pin.getFrameJacobian(model, data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)[rows]
            else:
                y[sl] = self._out_value(o)
                J[sl] = self._out_jacobian(o)
        return y, J

    def output_hessian(self, q: np.ndarray, w: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """``Σ_i w_i ∂²y_i/∂q²``, shape (nv, nv): world-position rows from Pinocchio's
        kinematic Hessians; orientation and relative rows by central differences of their
        analytic Jacobian along each tangent direction (``pin.integrate``)."""
        return self.output_second_derivatives(q, np.zeros(self.nv), w, step)[1]

    def output_second_derivatives(
        self, q: np.ndarray, v: np.ndarray, w: np.ndarray, step: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """``∂(J_y(q) v)/∂q`` (ny, nv) and ``Σ_i w_i ∂²y_i/∂q²`` (nv, nv) from one
        kinematic-Hessian pass (the stabilized servo rows need both); orientation and
        relative rows by central differences of their analytic Jacobian."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.computeJointKinematicHessians(model, data, q)
        dJv = np.zeros((self.ny, self.nv))
        H = np.zeros((self.nv, self.nv))
        rot_rows: list[int] = []
        i = 0
        for o in self.outputs:
            if not o.plain:
                rot_rows.extend(range(i, i + o.size))
                i += o.size
                continue
            Hk = pin.getFrameKinematicHessian(model, data, o.frame_id, pin.LOCAL_WORLD_ALIGNED)
            Hk = Hk.ravel(order="C").reshape((6, self.nv, self.nv), order="F")
            for r in o.rows:  # Hk[r, j, k] = ∂J[r, j]/∂q_k
                dJv[i] = v @ Hk[r]
                H += w[i] * Hk[r]
                i += 1
        if rot_rows:
            rows = np.array(rot_rows)
            for j in range(self.nv):
                e = np.zeros(self.nv)
                e[j] = step
                dJ = (
                    self.output_and_jacobian(pin.integrate(model, q, e))[1]
                    - self.output_and_jacobian(pin.integrate(model, q, -e))[1]
                )[rows] / (2 * step)
                dJv[rows, j] = dJ @ v
                H[:, j] += w[rows] @ dJ
        return dJv, 0.5 * (H + H.T)

    def frame_velocity_drift(self, q: np.ndarray, v: np.ndarray, step: float = 1e-6) -> np.ndarray:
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
                self._kinematics(qs)
                jl.append(pin.Jlog3(o.reference_matrix.T @ self.data.oMf[o.frame_id].rotation))
            out[idx] = out[idx] + (((jl[0] - jl[1]) / (2 * step)) @ om)[o.rows]
        for idx, o in generic:
            jv = []
            for sgn in (1.0, -1.0):
                pin.computeJointJacobians(self.model, self.data, pin.integrate(self.model, q, sgn * step * v))
                pin.updateFramePlacements(self.model, self.data)
                jv.append(self._out_jacobian(o) @ v)
            out[idx] = (jv[0] - jv[1]) / (2 * step)
        return np.concatenate(out) if out else np.zeros(0)

    def with_actuated(self, joints: list[str]) -> System:
        """A copy where ``joints`` (passive here) are actuated too; their springs stay."""
        passive = [p for p in self.passive if p.name not in joints]
        extra = [p for p in self.passive if p.name in joints]
        sys = System(
            self.model,
            self.actuated + [p.name for p in extra],
            passive,
            self.outputs,
            gravity=self.model.gravity.linear,
            plane=self.plane,
            name=self.name + "+actuated",
            source=self.source,
            urdf=self.urdf,
            package_dirs=self.package_dirs,
            closures=self.closures,
        )
        for p in extra:
            jm = sys.model.joints[sys.model.getJointId(p.name)]
            sys.K[jm.idx_v] = p.stiffness
            sys.D[jm.idx_v] = p.damping
            sys._elastic = bool(np.any(sys.K))
        sys.locked = dict(self.locked)
        return sys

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
        path = Path(path)
        sec = Section(data, path)
        sec.check_keys(
            [
                "name",
                "urdf",
                "robot",
                "gravity",
                "plane",
                "actuated",
                "passive",
                "outputs",
                "package_dirs",
                "closures",
                "base",
                "locked",
                "flexible",
            ]
        )
        package_dirs = [str((path.parent / p).resolve()) for p in sec.strings("package_dirs", [])]
        if "robot" in sec:  # a robot by name from example-robot-data (ffplanner.model.robots)
            if "urdf" in sec:
                raise sec.error("robot", "give either 'robot' or 'urdf', not both")
            urdf = robots.urdf_path(sec.string("robot"), file=path, field="robot")
            package_dirs += robots.package_dirs()
        else:
            urdf_rel = sec.string("urdf")
            urdf = (path.parent / urdf_rel).resolve()
        try:
            model = _build_model(urdf, package_dirs, sec.string("base", "fixed", choices=list(BASES)))
        except ModelError as exc:
            raise ModelError(f"{exc} (named by field 'urdf' of {path})", file=None) from None
        flex: list[Any] = []  # links made flexible (docs/flexible.md): a transformed URDF, elastic joints
        if sec.raw("flexible", None) is not None:
            from ffplanner.model import flexible_urdf

            urdf, flex = flexible_urdf.apply(
                sec.section("flexible"), Path(urdf), sec.raw("plane", None), model
            )
            model = _build_model(urdf, package_dirs, sec.string("base", "fixed", choices=list(BASES)))
        locked = _locked_values(sec, model, path)
        if locked:
            model = lock_joints(model, locked)
        gravity = np.array(sec.vector("gravity", [0.0, 0.0, -9.81], size=3))
        plane = sec.string("plane", None) if sec.raw("plane", None) is not None else None
        if plane is not None and plane not in _PLANES:
            raise sec.error("plane", f"got '{plane}'", expected="one of xy, xz, yz")
        joints = [model.names[i] for i in range(1, model.njoints)]
        psec = sec.section("passive", {})
        # default: every joint neither passive nor locked is actuated, in model order
        flex_names = {f.name for f in flex}
        actuated = sec.strings(
            "actuated", [j for j in joints if j not in psec.keys() and j not in flex_names]
        )
        for i, j in enumerate(actuated):
            if j in locked:
                raise sec.error(
                    f"actuated[{i}]", f"joint '{j}' is locked", expected="a joint not listed under 'locked'"
                )
            if j not in joints:
                raise UnknownNameError("joint", j, joints, file=path, field=f"actuated[{i}]")
        passive = []
        for jname in psec.keys():
            if jname in locked:
                raise psec.error(
                    jname, f"joint '{jname}' is locked", expected="a joint not listed under 'locked'"
                )
            if jname not in joints:
                raise UnknownNameError("joint", jname, joints, file=path, field=f"passive.{jname}")
            jsec = (
                psec.section(jname, {})
                if psec.raw(jname) is not None
                else Section({}, path, psec.field(jname))
            )
            jsec.check_keys(["stiffness", "damping", "rest"])
            passive.append(
                PassiveJoint(
                    jname,
                    jsec.number("stiffness", 0.0, low=0.0),
                    jsec.number("damping", 0.0, low=0.0),
                    jsec.number("rest", 0.0),
                )
            )
        passive += [PassiveJoint(f.name, f.stiffness, f.damping) for f in flex if f.name not in psec.keys()]
        frames = [f.name for f in model.frames]
        outputs = []
        osec = sec.section("outputs")
        if not osec.keys():
            raise osec.error(None, "no outputs defined", expected="at least one named output")
        for oname in osec.keys():
            o = osec.section(oname)
            o.check_keys(["frame", "components", "kind", "reference_rpy", "relative_to", "offset"])
            frame = o.string("frame")
            if not model.existFrame(frame):
                raise UnknownNameError("frame", frame, frames, file=path, field=o.field("frame"))
            if "offset" in o:  # a point fixed in the frame: add an operational frame for it
                off = np.array(o.vector("offset", size=3))
                parent = model.frames[model.getFrameId(frame)]
                placement = parent.placement * pin.SE3(np.eye(3), off)
                frame = f"{oname}@{frame}"
                model.addFrame(
                    pin.Frame(
                        frame,
                        parent.parentJoint,
                        model.getFrameId(parent.name),
                        placement,
                        pin.FrameType.OP_FRAME,
                    )
                )
            comps = o.strings("components")
            if not comps or len(set(comps)) != len(comps) or any(c not in _AXES for c in comps):
                raise o.error("components", f"got {comps!r}", expected="distinct axes among x, y, z")
            kind = o.string("kind", "position", choices=["position", "orientation"])
            ref = np.eye(3)
            if "reference_rpy" in o:
                if kind != "orientation":
                    raise o.error("reference_rpy", "only orientation outputs have a reference")
                ref = pin.rpy.rpyToMatrix(*o.vector("reference_rpy", size=3))
            rel = o.string("relative_to") if "relative_to" in o else None
            if rel is not None and not model.existFrame(rel):
                raise UnknownNameError("frame", rel, frames, file=path, field=o.field("relative_to"))
            outputs.append(
                Output(
                    oname,
                    frame,
                    model.getFrameId(frame),
                    tuple(comps),
                    kind,
                    tuple(float(x) for x in ref.ravel()),
                    rel,
                    model.getFrameId(rel) if rel is not None else -1,
                )
            )
        closures = _parse_closures(sec, model, plane, path)
        system = cls(
            model,
            actuated,
            passive,
            outputs,
            gravity=gravity,
            plane=plane,
            name=sec.string("name", path.parent.name),
            source=path,
            urdf=str(urdf),
            package_dirs=package_dirs,
            closures=closures,
        )
        system.locked = dict(locked)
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


def _locked_values(sec: Section, model: pin.Model, path: Path) -> dict[str, float]:
    """``locked: {joint: value}`` [rad or m] of a system file, checked against ``model``."""
    if sec.raw("locked", None) is None:
        return {}
    lsec = sec.section("locked")
    joints = [model.names[i] for i in range(1, model.njoints)]
    out: dict[str, float] = {}
    for name in lsec.keys():
        if name not in joints:
            raise UnknownNameError("joint", name, joints, file=path, field=lsec.field(name))
        jm = model.joints[model.getJointId(name)]
        if jm.nv != 1:
            raise lsec.error(
                name,
                f"joint '{name}' has {jm.nv} velocity coordinates",
                expected="a 1-DOF joint (revolute, prismatic or continuous)",
            )
        value = lsec.number(name)
        lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
        if (
            jm.nq == 1
            and np.isfinite(lo)
            and np.isfinite(hi)
            and lo < hi
            and not lo - 1e-9 <= value <= hi + 1e-9
        ):
            raise lsec.error(
                name, f"{value} is outside the joint's URDF limits", expected=f"a value in [{lo:g}, {hi:g}]"
            )
        out[name] = value
    if len(out) == len(joints):
        raise sec.error("locked", "every movable joint is locked", expected="at least one joint left free")
    return out


def lock_joints(model: pin.Model, locked: dict[str, float]) -> pin.Model:
    """``model`` with the joints of ``locked`` (name → value [rad or m]) welded at their
    value: Pinocchio's ``buildReducedModel``; their links stay as frames, so outputs
    and meshes on them still work."""
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jm = model.joints[model.getJointId(name)]
        ids.append(model.getJointId(name))
        if jm.nq == 1:
            q_ref[jm.idx_q] = value
        else:  # continuous: (cos, sin)
            q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
    return pin.buildReducedModel(model, sorted(ids), q_ref)


def _parse_closures(sec: Section, model: pin.Model, plane: str | None, path: Path) -> list:
    from ffplanner.model.closures import KINDS, make_closure

    raw = sec.raw("closures", [])
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise sec.error("closures", f"got {raw!r}", expected="a list of {frames: [a, b], type: ...}")
    frames = [f.name for f in model.frames]
    out = []
    for i, item in enumerate(raw):
        c = Section(item, path, f"closures[{i}]")
        c.check_keys(["name", "frames", "type"])
        pair = c.strings("frames")
        if len(pair) != 2 or pair[0] == pair[1]:
            raise c.error("frames", f"got {pair!r}", expected="two different frame names")
        for j, f in enumerate(pair):
            if not model.existFrame(f):
                raise UnknownNameError("frame", f, frames, file=path, field=f"closures[{i}].frames[{j}]")
        kind = c.string("type", "planar_point" if plane else "point", choices=list(KINDS))
        if kind == "planar_point" and plane is None:
            raise c.error(
                "type",
                "a planar_point closure needs the system's 'plane'",
                expected="plane: xy (or xz, yz) at the top of the system file",
            )
        out.append(make_closure(c.string("name", f"closure{i}"), model, pair[0], pair[1], kind, plane))
    return out


def load_system(
    name: str,
    passive: dict[str, dict],
    outputs: dict[str, dict],
    actuated: list[str] | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    base: str = "fixed",
    locked: dict[str, float] | None = None,
):
    """A :class:`ffplanner.model.system.System` for robot ``name`` with an overlay given in
    Python (the same fields as ``system.yaml``).

    Args:
        name: robot name (:func:`ffplanner.model.robots.available`).
        passive: ``{joint: {stiffness: c, damping: d, rest: q0}}``.
        outputs: ``{name: {frame: ..., components: [...], kind: ..., reference_rpy: ...}}``.
        actuated: actuated joints (default: every joint neither passive nor locked, in
            model order).
        gravity: [m/s²].
        base: ``"fixed"``, ``"free-flyer"`` or ``"planar"`` (a root joint named ``base``;
            list it in ``passive`` for a floating machine).
        locked: ``{joint: value}`` [rad or m]: joints welded at a value (Pinocchio's
            reduced model).

    Example::

        load_system("ur5", {"elbow_joint": {"stiffness": 300.0, "damping": 2.0}},
                    {"tool": {"frame": "tool0", "components": ["x", "y", "z"]}})
    """
    robots.urdf_path(name)  # an unknown name lists the valid ones
    data = {
        "name": name,
        "robot": name,
        "gravity": list(gravity),
        "base": base,
        "passive": {k: dict(v or {}) for k, v in passive.items()},
        "outputs": {k: dict(v) for k, v in outputs.items()},
    }
    if actuated is not None:
        data["actuated"] = list(actuated)
    if locked:
        data["locked"] = {k: float(v) for k, v in locked.items()}
    return System.from_dict(data, Path(f"<robot {name}>"))
