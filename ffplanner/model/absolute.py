"""The absolute-coordinate formulation (paper §3.1.2), generated from a planar URDF tree.

Each body gets its own planar pose ``(x, y, θ)`` — the position of its centre of mass
and the orientation of its joint frame — so the mass matrix is constant and diagonal,
there are no velocity-dependent inertia forces, and the joints become algebraic
constraints with Lagrange multipliers (a DAE). Design choice: every joint keeps its
relative coordinate ``s_j`` as an auxiliary (massless) coordinate defined by the
joint's constraints, so actuation ``A``, springs ``K`` and dampers ``D`` stay constant
and act on ``s_j`` exactly as in minimal coordinates; each joint contributes 3 rows
(the 2 point equations of the paper and the one that defines ``s_j``). The joint
coordinates come first in ``q``: ``q[:, :nj]`` equals the minimal coordinates.

Loop closures and outputs of the minimal system carry over (frame positions on their
bodies); outputs keep their names.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ffplanner.errors import ConfigError

_S = np.array([[0.0, -1.0], [1.0, 0.0]])  # d R(θ)/dθ = S R(θ)


def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


class _Expr2:
    """A planar vector ``Σ c_i q_i + Σ R(q_θ + φ) w (q_s)`` with its derivatives."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.lin: list[tuple[int, np.ndarray]] = []
        self.rot: list[tuple[int | None, float, np.ndarray, int | None]] = []
        self.const = np.zeros(2)

    def add_lin(self, i: int, c) -> _Expr2:
        self.lin.append((i, np.asarray(c, dtype=float)))
        return self

    def add_rot(self, th: int | None, phi: float, w, s: int | None = None) -> _Expr2:
        w = np.asarray(w, dtype=float)
        if th is None and s is None:
            self.const = self.const + _rot(phi) @ w
        else:
            self.rot.append((th, phi, w, s))
        return self

    def value_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self.const.copy()
        J = np.zeros((2, self.n))
        for i, c in self.lin:
            v += c * q[i]
            J[:, i] += c
        for th, phi, w, s in self.rot:
            Rw = _rot((q[th] if th is not None else 0.0) + phi) @ w
            f = q[s] if s is not None else 1.0
            v += Rw * f
            if th is not None:
                J[:, th] += _S @ Rw * f
            if s is not None:
                J[:, s] += Rw
        return v, J

    def hessian(self, q: np.ndarray, lam2: np.ndarray) -> np.ndarray:
        """``∇²(λᵀ f)`` (n, n)."""
        H = np.zeros((self.n, self.n))
        for th, phi, w, s in self.rot:
            Rw = _rot((q[th] if th is not None else 0.0) + phi) @ w
            f = q[s] if s is not None else 1.0
            if th is not None:
                H[th, th] += -lam2 @ Rw * f
                if s is not None:
                    d = lam2 @ (_S @ Rw)
                    H[th, s] += d
                    H[s, th] += d
        return H


class AbsoluteSystem:
    """The absolute-coordinate twin of a planar :class:`ffplanner.System` (plane ``xy``).

    Same interface as ``System`` where the transcription needs it; coordinates
    ``q = (s_1 … s_nj, x_1, y_1, θ_1, …, x_nb, y_nb, θ_nb)``.
    """

    is_euclidean = True
    #: the transcription evaluates it node by node (no batched evaluation)
    batched_evaluation = False

    def __init__(self, minimal) -> None:
        if minimal.plane != "xy":
            raise ConfigError(
                f"got plane {minimal.plane!r}",
                file=minimal.source,
                field="plane",
                expected="plane: xy for the absolute-coordinate formulation",
            )
        if not minimal.is_euclidean:
            raise ConfigError(
                "the absolute-coordinate formulation needs 1-DOF revolute/prismatic joints",
                file=minimal.source,
            )
        self.minimal = minimal
        model = minimal.model
        self.name = minimal.name + "[absolute]"
        self.source, self.urdf, self.plane = minimal.source, minimal.urdf, minimal.plane
        self.package_dirs = minimal.package_dirs
        # the minimal model: joint indices (idx_q = idx_v) of the minimal coordinates are
        # the indices of the joint coordinates here, so objectives and limits carry over
        self.model = minimal.model
        nj = model.njoints - 1
        self.nj = nj
        self.nq = self.nv = nj + 3 * nj
        n = self.nq
        self._body = {j: nj + 3 * (j - 1) for j in range(1, nj + 1)}  # offset of (x, y, θ)
        self._lever = {}
        # per joint: (placement in the parent body, its angle, revolute?) (see _joint_constraints)
        self._jinfo: dict[int, tuple[Any, float, bool]] = {}
        mass = np.zeros(n)
        g = np.asarray(model.gravity.linear, dtype=float)
        self.gravity_force = np.zeros(n)
        for j in range(1, nj + 1):
            Y = model.inertias[j]
            b = self._body[j]
            self._lever[j] = np.asarray(Y.lever[:2], dtype=float)
            mass[b : b + 2] = Y.mass
            mass[b + 2] = Y.inertia[2, 2]
            self.gravity_force[b : b + 2] = Y.mass * g[:2]
        self.M = np.diag(mass)
        # joint constraints
        self._cons: list[tuple[str, object]] = []
        for j in range(1, nj + 1):
            self._joint_constraints(model, j)
        for c in minimal.closures:
            if c.kind != "planar_point":
                raise ConfigError(
                    f"closure '{c.name}' is '{c.kind}'",
                    file=minimal.source,
                    field="closures",
                    expected="planar_point closures for the absolute-coordinate formulation",
                )
            e = self._frame_expr(model, c.frame_a_id, 1.0)
            self._frame_expr(model, c.frame_b_id, -1.0, e)
            self._cons.append(("vec", e))
        self.nlam = sum(2 if kind == "vec" else 1 for kind, _ in self._cons)
        self.closures = minimal.closures
        # outputs
        self.outputs = minimal.outputs
        # (expression, rows): a translation _Expr2, or ("ang", θ index, offset) for angles
        self._out: list[tuple[Any, Any]] = []
        for o in self.outputs:
            if o.relative_to is not None:
                raise ConfigError(
                    f"output '{o.name}' is relative to frame '{o.relative_to}'",
                    file=minimal.source,
                    field=f"outputs.{o.name}.relative_to",
                    expected="world-frame outputs for the absolute formulation",
                )
            if o.kind == "orientation":
                if tuple(o.components) != ("z",):
                    raise ConfigError(
                        f"output '{o.name}' uses {list(o.components)}",
                        file=minimal.source,
                        field=f"outputs.{o.name}.components",
                        expected="[z] (rotation in the plane) for the absolute formulation",
                    )
                # planar: log3(R_refᵀ R)_z = θ_frame − θ_ref (no wrap near the reference)
                f = model.frames[o.frame_id]
                Rf = f.placement.rotation
                Rref = o.reference_matrix
                c0 = math.atan2(Rf[1, 0], Rf[0, 0]) - math.atan2(Rref[1, 0], Rref[0, 0])
                self._out.append((("ang", self._theta(f.parentJoint), c0), None))
                continue
            if any(c == "z" for c in o.components):
                raise ConfigError(
                    f"output '{o.name}' uses z",
                    file=minimal.source,
                    field=f"outputs.{o.name}.components",
                    expected="x and y only in a planar absolute formulation",
                )
            self._out.append((self._frame_expr(model, o.frame_id, 1.0), o.rows))
        self.ny = minimal.ny
        # actuation, springs, dampers on the joint coordinates
        self.nu = minimal.nu
        self.actuated = minimal.actuated
        self.passive = minimal.passive
        self.A = np.zeros((n, self.nu))
        self.A[:nj] = minimal.A
        self.K = np.zeros(n)
        self.K[:nj] = minimal.K
        self.D = np.zeros(n)
        self.D[:nj] = minimal.D
        self.q_rest = np.zeros(n)
        self.q_rest[:nj] = minimal.q_rest
        self.massless_v = np.arange(nj)  # the joint coordinates carry no inertia
        self.passive_v = minimal.passive_v
        self.actuated_v = minimal.actuated_v

    # ----------------------------------------------------------- building
    def _theta(self, j: int) -> int | None:
        return None if j == 0 else self._body[j] + 2

    def _origin_expr(self, j: int, sign: float, e: _Expr2) -> _Expr2:
        """Joint-frame origin of body j: COM − R(θ_j) c_j (ground: 0)."""
        if j == 0:
            return e
        b = self._body[j]
        e.add_lin(b, [sign, 0.0]).add_lin(b + 1, [0.0, sign])
        return e.add_rot(b + 2, 0.0, -sign * self._lever[j])

    def _frame_expr(self, model, fid: int, sign: float, e: _Expr2 | None = None) -> _Expr2:
        f = model.frames[fid]
        j = f.parentJoint
        e = e or _Expr2(self.nq)
        self._origin_expr(j, sign, e)
        return e.add_rot(self._theta(j), 0.0, sign * np.asarray(f.placement.translation[:2]))

    def _joint_constraints(self, model, j: int) -> None:
        jm = model.joints[j]
        P = model.parents[j]
        Mj = model.jointPlacements[j]
        R = Mj.rotation
        if abs(R[2, 2] - 1.0) > 1e-9:
            raise ConfigError(
                f"joint '{model.names[j]}' is not in the xy plane (its placement rotates out of the plane)",
                file=self.minimal.source,
            )
        th0 = math.atan2(R[1, 0], R[0, 0])
        kind = jm.shortname()
        s = j - 1  # joint coordinate index
        if kind in ("JointModelRZ",):
            axis, rev = None, True
        elif kind == "JointModelRevoluteUnaligned" and abs(abs(jm.axis[2]) - 1) < 1e-12:
            axis, rev = None, True
            if jm.axis[2] < 0:
                raise ConfigError(
                    f"joint '{model.names[j]}': axis -z is not supported", file=self.minimal.source
                )
        elif kind in ("JointModelPX", "JointModelPY"):
            axis, rev = np.array([1.0, 0.0]) if kind == "JointModelPX" else np.array([0.0, 1.0]), False
        elif kind == "JointModelPrismaticUnaligned" and abs(jm.axis[2]) < 1e-12:
            axis, rev = np.asarray(jm.axis[:2], dtype=float), False
        else:
            raise ConfigError(
                f"joint '{model.names[j]}' ({kind}) does not move in the xy plane",
                file=self.minimal.source,
                expected="revolute about z or prismatic along x/y",
            )
        # position: origin_j − origin_P − R(θ_P) o_j − R(θ_P + θ0) e s = 0
        e = _Expr2(self.nq)
        self._origin_expr(j, 1.0, e)
        self._origin_expr(P, -1.0, e)
        e.add_rot(self._theta(P), 0.0, -np.asarray(Mj.translation[:2]))
        if not rev:
            assert axis is not None  # prismatic joints have one
            e.add_rot(self._theta(P), th0, -axis, s)
        self._jinfo[j] = (P, th0, rev)
        self._cons.append(("vec", e))
        # orientation: θ_j − θ_P − θ0 − s (revolute) = 0
        lin = [(self._theta(j), 1.0)]
        if P:
            lin.append((self._theta(P), -1.0))
        if rev:
            lin.append((s, -1.0))
        self._cons.append(("ang", (lin, -th0)))

    # ------------------------------------------------------------- names
    @property
    def joint_names(self) -> list[str]:
        return self.minimal.joint_names

    @property
    def coordinate_names(self) -> list[str]:
        names = list(self.minimal.joint_names)
        for j in range(1, self.nj + 1):
            body = self.body_names[j - 1]
            names += [f"{body}.x", f"{body}.y", f"{body}.theta"]
        return names

    @property
    def body_names(self) -> list[str]:
        """The URDF link moved by each joint (the first body frame on it)."""
        model = self.minimal.model
        out = []
        for j in range(1, self.nj + 1):
            names = [f.name for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY]
            out.append(names[0] if names else model.names[j])
        return out

    @property
    def output_names(self) -> list[str]:
        return self.minimal.output_names

    def output_labels(self) -> list[str]:
        return self.minimal.output_labels()

    def output_slice(self, name: str) -> slice:
        return self.minimal.output_slice(name)

    # ---------------------------------------------------------- dynamics
    def elastic_displacement(self, q: np.ndarray) -> np.ndarray:
        return q - self.q_rest

    def dynamics(self, q, v, qdd, u):
        """``M qdd − f_gravity + K (q − q_rest) + D v − A u`` (closure forces added by the
        transcription), shape (nv,)."""
        return self.M @ qdd - self.gravity_force + self.K * (q - self.q_rest) + self.D * v - self.A @ u

    def inverse_dynamics(self, q, v, qdd):
        return self.dynamics(q, v, qdd, np.zeros(self.nu))

    def dynamics_derivatives(self, q, v, qdd):
        return np.diag(self.K), np.diag(self.D), self.M.copy()

    def dynamics_gradient(self, q, v, qdd, mu):
        return np.concatenate([self.K * mu, self.D * mu, self.M @ mu])

    def dynamics_hessian(self, q, v, qdd, mu, step: float = 1e-6):
        return np.zeros((3 * self.nv, 3 * self.nv))  # linear dynamics

    # ----------------------------------------------------------- closures
    def closure(self, q):
        phi, rows = [], []
        for kind, e in self._cons:
            if kind == "vec":
                val, J = e.value_jac(q)
                phi.append(val)
                rows.append(J)
            else:
                lin, c0 = e
                J = np.zeros((1, self.nq))
                val = c0
                for i, c in lin:
                    val += c * q[i]
                    J[0, i] += c
                phi.append([val])
                rows.append(J)
        return np.concatenate(phi), np.vstack(rows)

    def closure_force_derivative(self, q, lam):
        H = np.zeros((self.nq, self.nq))
        i = 0
        for kind, e in self._cons:
            if kind == "vec":
                H += e.hessian(q, lam[i : i + 2])
                i += 2
            else:
                i += 1
        return H

    # ------------------------------------------------------------ outputs
    def output_and_jacobian(self, q):
        ys, Js = [], []
        for e, rows in self._out:
            if rows is None:  # planar orientation: linear in the body angle
                _, th, c0 = e
                J = np.zeros((1, self.nq))
                J[0, th] = 1.0
                ys.append(np.array([q[th] + c0]))
                Js.append(J)
                continue
            val, J = e.value_jac(q)
            ys.append(val[rows])
            Js.append(J[rows])
        return np.concatenate(ys), np.vstack(Js)

    def output(self, q):
        return self.output_and_jacobian(q)[0]

    def output_jacobian(self, q):
        return self.output_and_jacobian(q)[1]

    def output_hessian(self, q, w):
        H = np.zeros((self.nq, self.nq))
        i = 0
        for e, rows in self._out:
            if rows is None:
                i += 1
                continue
            lam2 = np.zeros(2)
            for r in rows:
                lam2[r] = w[i]
                i += 1
            H += e.hessian(q, lam2)
        return H

    def output_second_derivatives(self, q, v, w):
        """``∂(J_y v)/∂q`` (ny, nv) and ``Σ w_i ∇²y_i`` (nv, nv) from the output Hessians
        (``∇²y_i v`` row by row)."""
        eye = np.eye(self.ny)
        dJv = np.array([self.output_hessian(q, eye[i]) @ v for i in range(self.ny)])
        return dJv.reshape(self.ny, self.nv), self.output_hessian(q, w)

    def output_second_derivatives_all(self, Q, V, W):
        """:meth:`output_second_derivatives` of every node: (N, ny, nv), (N, nv, nv)."""
        pairs = [self.output_second_derivatives(q, v, w) for q, v, w in zip(Q, V, W, strict=True)]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def output_hessians_all(self, Q, W):
        """:meth:`output_hessian` of every node, (N, nv, nv)."""
        return np.array([self.output_hessian(q, w) for q, w in zip(Q, W, strict=True)])

    # -------------------------------------------------------------- maps
    def from_minimal(self, qm: np.ndarray) -> np.ndarray:
        """Absolute coordinates of the minimal configuration ``qm`` (nq_min,)."""
        model, data = self.minimal.model, self.minimal.data
        pin.forwardKinematics(model, data, qm)
        q = np.zeros(self.nq)
        q[: self.nj] = qm
        for j in range(1, self.nj + 1):
            oMi = data.oMi[j]
            b = self._body[j]
            q[b : b + 2] = (oMi.translation + oMi.rotation @ model.inertias[j].lever)[:2]
            P, th0, rev = self._jinfo[j]  # θ accumulated along the tree (no 2π wrap)
            q[b + 2] = (q[self._body[P] + 2] if P else 0.0) + th0 + (qm[j - 1] if rev else 0.0)
        return q

    def initial_guess(self, nlp, seed):
        """The minimal rigid guess mapped to absolute coordinates (velocities and
        accelerations by central differences of the map along the motion)."""
        from dataclasses import replace

        from ffplanner.transcription.guess import rigid_guess
        from ffplanner.transcription.nlp import transcribe

        mnlp = transcribe(replace(nlp.problem, system=self.minimal), nlp.options)
        z = mnlp.split(rigid_guess(mnlp, seed))
        N = nlp.N
        Q = np.empty((N, self.nq))
        V = np.empty((N, self.nv))
        QDD = np.empty((N, self.nv))
        d = 1e-4
        for k in range(N):
            q, v, a = z["q"][k], z["v"][k], z["qdd"][k]
            qp = self.from_minimal(q + d * v + 0.5 * d * d * a)
            qm = self.from_minimal(q - d * v + 0.5 * d * d * a)
            Q[k] = self.from_minimal(q)
            for arr in (qp, qm):  # keep angles on the branch of Q[k]
                arr[self.nj :] = Q[k, self.nj :] + np.angle(np.exp(1j * (arr[self.nj :] - Q[k, self.nj :])))
            V[k] = (qp - qm) / (2 * d)
            QDD[k] = (qp - 2 * Q[k] + qm) / (d * d)
        for k in range(1, N):  # continuous angles along the motion
            Q[k, self.nj :] = Q[k - 1, self.nj :] + np.angle(
                np.exp(1j * (Q[k, self.nj :] - Q[k - 1, self.nj :]))
            )
        A = nlp.options.scheme.pseudo_accelerations(QDD)
        U = z["u"].copy()
        lam = np.zeros((N, self.nlam))
        for k in range(N):
            tau = self.inverse_dynamics(Q[k], V[k], QDD[k]) - self.A @ U[k]
            B = self.closure(Q[k])[1]
            lam[k] = np.linalg.lstsq(B.T, -tau, rcond=None)[0]
        return nlp.join(Q, V, QDD, A, lam, U)
