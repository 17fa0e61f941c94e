"""Direct transcription (Eqs. 9–20): the optimal-control problem as one sparse NLP.

Design variables per node ``k`` (Eq. 16), in tangent coordinates for the step:
``x_k = (q_k, v_k, qdd_k, a_k, λ_k, u_k)``; the iterate stores ``q`` with its
``nq`` configuration coordinates (Lie-group joints) and steps are retracted with
Pinocchio's ``integrate``.

Equality constraints ``c(x) = 0``, in this row order:

1. the consistent generalized-α start ``a_1 − qdd_1 = 0`` (optional, default on);
2. dynamics at every node, Eq. (12): ``M qdd + h + K (q − q_rest) + D v − A u = 0``;
3. servo constraints at every node, Eq. (3): ``y(q_k) − y_d(t_k) = 0``;
4. generalized-α formulae on every interval, Eq. (13): velocity, position, pseudo-acceleration.

With ``stabilized=True`` the servo constraints are also imposed at velocity level,
``J_y(q_k) v_k = ẏ_d(t_k)``, and the position update gets the correction
``J_y(q_{k+1})ᵀ ν_{k+1}`` with ``ν_k`` (ny per node, ``ν_1 = 0``) as extra unknowns: the
stabilized index-2 generalized-α of Arnold, Cardona & Brüls (GGL), applied to the servo
constraints. It removes most of the node-to-node oscillation of ``u`` where the
prescribed motion is not smooth (the jerk jumps of the quintic law).

The sparsity patterns of the constraint Jacobian and of the Lagrangian Hessian are
built once (:class:`NLP`); each evaluation only fills value arrays.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from ffplanner.analysis.zero_dynamics import HorizonAdvice
from ffplanner.errors import ConfigError
from ffplanner.transcription.scheme import GeneralizedAlpha

_log = logging.getLogger(__name__)

HESSIANS = ("exact", "gauss-newton")


@dataclass(frozen=True)
class TranscriptionOptions:
    """How the problem is discretized.

    Attributes:
        scheme: the generalized-α parameters (from ρ∞).
        consistent_start: impose ``a_1 = qdd_1`` (well-posedness, docs/verification.md).
        multiplier_regularization: ``ε_λ`` of ``ε_λ Σ h ‖λ‖²`` for loop-closure systems: the
            multipliers have spurious generalized-α modes of their own that no control sees
            (on the four-bar, ε_λ = 1e-8 leaves the SQP crawling; 1e-6 converges in 3
            iterations and moves J by 1e-10 relative); J is reported without it.
        control_regularization: ``ε`` of the term ``ε Σ h ‖u‖²`` [1/N² s] added to the
            objective for well-posedness; J is reported without it.
        hessian: ``"gauss-newton"`` (the objective's exact Hessian, constraint curvature
            left out: on the reference cases it converges in as many iterations as the
            full one, at a third of the cost) or ``"exact"`` (plus the curvature of the
            dynamics and the servo constraints weighted by their multipliers).
        convexify: clip negative eigenvalues of each node's Hessian block (needed by the
            ProxSuite backend with ``hessian="exact"``; the KKT backend does not need it).
        stabilized: servo constraints at position and velocity level with the GGL
            correction in the position update (see the module docstring). On the serial
            case at N = 100 it brings T1 from 2.7 % to 1.0 % of stable inversion.
    """

    scheme: GeneralizedAlpha = field(default_factory=GeneralizedAlpha)
    consistent_start: bool = True
    control_regularization: float = 1e-8
    multiplier_regularization: float = 1e-6
    hessian: str = "gauss-newton"
    convexify: bool = False
    stabilized: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, GeneralizedAlpha):
            raise ConfigError("scheme must be a GeneralizedAlpha", field="scheme")
        if not self.control_regularization >= 0:
            raise ConfigError(
                f"got {self.control_regularization!r}",
                field="regularization.control",
                expected="a number >= 0",
            )
        if self.hessian not in HESSIANS:
            raise ConfigError(
                f"got {self.hessian!r}", field="solver.hessian", expected="one of " + ", ".join(HESSIANS)
            )
        if self.stabilized and self.hessian == "exact":
            raise ConfigError(
                "the stabilized servo constraints have no exact Hessian here",
                field="scheme.stabilized",
                expected="false, or solver.hessian: gauss-newton",
            )


class _Pattern:
    """A fixed sparsity pattern assembled from blocks; values are filled per evaluation."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self.slices: dict[str, slice] = {}
        self.nnz = 0

    def add(self, name: str, rows: np.ndarray, cols: np.ndarray) -> None:
        rows, cols = np.broadcast_arrays(rows, cols)
        self._rows.append(rows.ravel())
        self._cols.append(cols.ravel())
        self.slices[name] = slice(self.nnz, self.nnz + rows.size)
        self.nnz += rows.size

    def finalize(self) -> None:
        rows = np.concatenate(self._rows).astype(np.int64)
        cols = np.concatenate(self._cols).astype(np.int64)
        key = cols * self.shape[0] + rows
        if len(np.unique(key)) != len(key):
            raise RuntimeError("duplicate entries in a sparsity pattern")
        self.order = np.lexsort((rows, cols))
        self.indices = rows[self.order].astype(np.int32)
        counts = np.bincount(cols, minlength=self.shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.rows, self.cols = rows, cols
        self.data = np.zeros(self.nnz)

    def matrix(self) -> sp.csc_matrix:
        return sp.csc_matrix((self.data[self.order], self.indices, self.indptr), shape=self.shape)


class NLP:
    """The transcribed problem: ``min f(x)  s.t.  c(x) = 0,  l ≤ C x ≤ u``.

    Build it with :func:`transcribe`. The iterate ``x`` is a flat vector of length
    ``n_store`` (``q`` with ``nq`` entries per node); steps ``d`` have length ``n``
    (tangent coordinates). For Euclidean models both coincide.
    """

    def __init__(self, problem, options: TranscriptionOptions) -> None:
        self.problem = problem
        self.options = options
        self.system = sys = problem.system
        self.horizon = hz = problem.reference.horizon
        self.N = N = hz.nodes
        self.t = hz.times
        self.hk = np.diff(self.t)  # the step of every interval [s] (non-uniform grids)
        self.h = hz.step  # the mean step [s] (the step of a uniform grid)
        # weight of node k in the regularization sums ε Σ h ‖·‖²: its interval's step,
        # the last node that of the last interval
        self.reg_weight = np.append(self.hk, self.hk[-1])
        # γ of every interval: constant on uniform grids, adapted where the step changes
        self.gamma_k = options.scheme.gammas(self.hk)
        self.y_des, self.yd_des, self.ydd_des = problem.reference(self.t)
        if self.y_des.shape[1] != sys.ny:
            raise ConfigError(
                f"the paths give {self.y_des.shape[1]} output components, the system has {sys.ny}",
                field="paths",
            )
        nq, nv, m, nu, ny = sys.nq, sys.nv, sys.nlam, sys.nu, sys.ny
        if m == 0:  # with closures, the guess first checks them for redundancy
            check_counts(sys)
        self.nq, self.nv, self.m, self.nu, self.ny = nq, nv, m, nu, ny
        self.stabilized = options.stabilized
        nn = ny if self.stabilized else 0  # GGL multipliers ν per node
        self.nnu = nn
        self.nx = 4 * nv + m + nu + nn  # tangent size per node
        self.nxs = nq + 3 * nv + m + nu + nn  # stored size per node
        self.n = N * self.nx
        self.n_store = N * self.nxs
        self.euclidean = sys.is_euclidean
        # column offsets (tangent) and storage offsets within a node
        self.off = {
            "q": 0,
            "v": nv,
            "qdd": 2 * nv,
            "a": 3 * nv,
            "lam": 4 * nv,
            "u": 4 * nv + m,
            "nu": 4 * nv + m + nu,
        }
        self.soff = {
            "q": 0,
            "v": nq,
            "qdd": nq + nv,
            "a": nq + 2 * nv,
            "lam": nq + 3 * nv,
            "u": nq + 3 * nv + m,
            "nu": nq + 3 * nv + m + nu,
        }
        # coordinates without inertia (the joint coordinates of the absolute formulation):
        # their generalized-alpha velocity/acceleration modes are seen by nothing else
        self.massless = np.asarray(getattr(sys, "massless_v", []), dtype=int)
        # the zero-dynamics advice on the pre/post-actuation, set by the planner
        self.horizon_advice: HorizonAdvice | None = None
        self._objective_setup()
        self._rows_setup()
        self._jacobian_setup()
        self._hessian_setup()
        from ffplanner.problem.limits import inequality_rows

        self.inequalities = inequality_rows(self, getattr(problem, "limits", None))
        self.n_in = self.inequalities.n_in
        self.C = self.inequalities.C
        self.C_store = self.inequalities.store_matrix
        self.lower = self.inequalities.lower
        self.upper = self.inequalities.upper

    @property
    def var_node(self) -> np.ndarray:
        """Node index of every tangent variable, shape (n,)."""
        return np.repeat(np.arange(self.N), self.nx)

    @property
    def row_node(self) -> np.ndarray:
        """Node index of every equality row, shape (n_eq,) (interval k → node k)."""
        rn = np.empty(self.n_eq, dtype=np.int64)
        if "start" in self.row:
            rn[self.row["start"]] = 0
        rn[self.row["dyn"]] = np.repeat(np.arange(self.N), self.nv)
        rn[self.row["servo"]] = np.repeat(np.arange(self.N), self.ny)
        if "clos" in self.row:
            rn[self.row["clos"]] = np.repeat(np.arange(self.N), self.m)
        rn[self.row["ga"]] = np.repeat(np.arange(self.N - 1), 3 * self.nv)
        if self.stabilized:
            rn[self.row["servo_v"]] = np.repeat(np.arange(self.N), self.ny)
            rn[self.row["start_nu"]] = 0
        if "start_clos" in self.row:
            rn[self.row["start_clos"]] = 0
        if "rest_start" in self.row:
            rn[self.row["rest_start"]] = 0
        if "rest_end" in self.row:
            rn[self.row["rest_end"]] = self.N - 1
        return rn

    # ------------------------------------------------------------- layout
    def cols(self, block: str, size: int) -> np.ndarray:
        """Column indices (N, size) of a block in every node."""
        return np.arange(self.N)[:, None] * self.nx + self.off[block] + np.arange(size)[None, :]

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Views ``q (N, nq), v, qdd, a (N, nv), lam (N, m), u (N, nu), nu (N, ny or 0)``
        into ``x``."""
        X = x.reshape(self.N, self.nxs)
        s = self.soff
        return {
            "q": X[:, s["q"] : s["v"]],
            "v": X[:, s["v"] : s["qdd"]],
            "qdd": X[:, s["qdd"] : s["a"]],
            "a": X[:, s["a"] : s["lam"]],
            "lam": X[:, s["lam"] : s["u"]],
            "u": X[:, s["u"] : s["nu"]],
            "nu": X[:, s["nu"] :],
        }

    def join(self, q, v, qdd, a, lam, u, nu=None) -> np.ndarray:
        """Flat iterate from the per-node arrays (``nu`` zero when not given)."""
        if nu is None:
            nu = np.zeros((self.N, self.nnu))
        return np.hstack([q, v, qdd, a, lam, u, nu]).ravel().copy()

    def retract(self, x: np.ndarray, d: np.ndarray, alpha: float = 1.0) -> np.ndarray:
        """``x ⊕ α d``: additive except for ``q``, which is integrated on the configuration manifold."""
        if self.euclidean:
            return x + alpha * d
        X = x.reshape(self.N, self.nxs).copy()
        Dm = d.reshape(self.N, self.nx)
        nq, nv = self.nq, self.nv
        for k in range(self.N):
            X[k, :nq] = pin.integrate(self.system.model, X[k, :nq], alpha * Dm[k, :nv])
        X[:, nq:] += alpha * Dm[:, nv:]
        return X.ravel()

    # ---------------------------------------------------------- objective
    def _objective_setup(self) -> None:
        sys = self.system
        wq = np.zeros(self.nv)
        wu = np.zeros(self.nu)
        for term in self.problem.objectives:
            for block, idx, w in term.weights(sys):
                (wq if block == "q" else wu)[idx] += w
        self.wq, self.wu = wq, wu
        # Eq. (11): Σ_{k=1}^{N-1} h_k L(x_k) (each node weighted by the interval it starts)
        self.node_weight = np.append(self.hk, 0.0)

    def _displacement(self, q: np.ndarray) -> np.ndarray:
        if self.euclidean:
            return q - self.system.q_rest
        return np.array([self.system.elastic_displacement(qk) for qk in q])

    def objective(self, x: np.ndarray, regularized: bool = True) -> float:
        """``J = Σ_{k<N} h (Σ w_q e² + Σ w_u u²)`` [+ ``ε Σ h ‖u‖²`` when ``regularized``]."""
        z = self.split(x)
        e = self._displacement(z["q"])
        w = self.reg_weight
        reg = (
            self.options.multiplier_regularization * float(w @ np.sum(z["lam"] ** 2, axis=1))
            + self.options.control_regularization * float(w @ np.sum(z["qdd"][:, self.massless] ** 2, axis=1))
            if regularized
            else 0.0
        )
        return (
            float(self.node_weight @ ((e**2) @ self.wq) + np.sum(self._u_weights(regularized) * z["u"] ** 2))
            + reg
        )

    def _u_weights(self, regularized: bool = True) -> np.ndarray:
        """Weights of ``u²`` per node (N, nu): the objective's, on nodes ``k < N`` (Eq. 11),
        plus the regularization ``ε h`` on every node (``u_N`` included, so no control
        is left without curvature)."""
        W = self.node_weight[:, None] * self.wu[None, :]
        if regularized:
            W = W + self.reg_weight[:, None] * self.options.control_regularization
        return W

    def objective_gradient(self, x: np.ndarray) -> np.ndarray:
        z = self.split(x)
        e = self._displacement(z["q"])
        G = np.zeros((self.N, self.nx))
        G[:, : self.nv] = 2 * self.node_weight[:, None] * self.wq[None, :] * e
        G[:, self.off["u"] : self.off["nu"]] = 2 * self._u_weights() * z["u"]
        if len(self.massless):  # ε Σ h qdd² on massless coordinates (their modes)
            G[:, self.off["qdd"] + self.massless] = (
                2
                * self.reg_weight[:, None]
                * self.options.control_regularization
                * z["qdd"][:, self.massless]
            )
        if self.m:  # ε Σ h ‖λ‖²: the multipliers' spurious modes get curvature too
            G[:, self.off["lam"] : self.off["u"]] = (
                2 * self.reg_weight[:, None] * self.options.multiplier_regularization * z["lam"]
            )
        return G.ravel()

    # -------------------------------------------------------- constraints
    def _rows_setup(self) -> None:
        N, nv, ny = self.N, self.nv, self.ny
        r = 0
        self.row = {}
        if self.options.consistent_start:
            self.row["start"] = slice(r, r + nv)
            r += nv
        self.row["dyn"] = slice(r, r + N * nv)
        r += N * nv
        self.row["servo"] = slice(r, r + N * ny)
        r += N * ny
        if self.m:  # loop closures Φ(q_k) = 0, Eq. (2)
            self.row["clos"] = slice(r, r + N * self.m)
            r += N * self.m
        self.row["ga"] = slice(r, r + (N - 1) * 3 * nv)
        r += (N - 1) * 3 * nv
        if self.stabilized:  # J_y(q_k) v_k = ẏ_d(t_k), and ν_1 = 0 (no update uses it)
            self.row["servo_v"] = slice(r, r + N * ny)
            r += N * ny
            self.row["start_nu"] = slice(r, r + ny)
            r += ny
        if self.m and self.options.consistent_start:
            # consistent DAE start: the velocity-level closure B(q_1) v_1 = 0 (without it
            # the generalized-alpha velocities drift off the constraint at O(h))
            self.row["start_clos"] = slice(r, r + self.m)
            r += self.m
        rest = getattr(self.problem, "rest", None)
        # rest rows: the velocities of the coordinates in self.rest_v vanish at node 1 / N
        self.rest_v = (
            np.arange(nv)
            if rest is None or rest.coordinates == "all"
            else np.asarray(self.system.passive_v, dtype=int)
        )
        nr = len(self.rest_v)
        if rest is not None and rest.start:
            self.row["rest_start"] = slice(r, r + nr)
            r += nr
        if rest is not None and rest.end:
            self.row["rest_end"] = slice(r, r + nr)
            r += nr
        self.n_eq = r

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """The equality-constraint vector ``c(x)``, shape (n_eq,)."""
        return self._evaluate(x, jacobian=False)[0]

    def _evaluate(self, x: np.ndarray, jacobian: bool):
        sys = self.system
        z = self.split(x)
        N, nv = self.N, self.nv
        c = np.empty(self.n_eq)
        if self.options.consistent_start:
            c[self.row["start"]] = z["a"][0] - z["qdd"][0]
        R = np.empty((N, nv))
        Y = np.empty((N, self.ny))
        if jacobian or self.stabilized:
            Jy = np.empty((N, self.ny, nv))
        if jacobian:
            dq = np.empty((N, nv, nv))
            dv = np.empty((N, nv, nv))
            Mm = np.empty((N, nv, nv))
        m = self.m
        if m:
            PHI = np.empty((N, m))
            BT = np.empty((N, nv, m))
        # the System's batch evaluation: Pinocchio node by node, springs/dampers/inputs
        # vectorized (other systems, e.g. the absolute formulation, go node by node)
        batch = jacobian and hasattr(sys, "evaluate_nodes")
        if batch:
            sys.evaluate_nodes(z["q"], z["v"], z["qdd"], z["u"], R, dq, dv, Mm, Y, Jy)
        for k in range(N) if (m or not batch) else ():
            qk, vk, ak = z["q"][k], z["v"][k], z["qdd"][k]
            if not batch:
                R[k] = sys.dynamics(qk, vk, ak, z["u"][k])
                if jacobian or self.stabilized:
                    Y[k], Jy[k] = sys.output_and_jacobian(qk)
                else:
                    Y[k] = sys.output(qk)
                if jacobian:
                    dq[k], dv[k], Mm[k] = sys.dynamics_derivatives(qk, vk, ak)
            if m:  # + Bᵀ λ in the dynamics, Eq. (1)
                PHI[k], Bk = sys.closure(qk)
                BT[k] = Bk.T
                R[k] += BT[k] @ z["lam"][k]
                if jacobian:
                    dq[k] += sys.closure_force_derivative(qk, z["lam"][k])
        if m:
            c[self.row["clos"]] = PHI.ravel()
            if "start_clos" in self.row:
                c[self.row["start_clos"]] = BT[0].T @ z["v"][0]
        c[self.row["dyn"]] = R.ravel()
        c[self.row["servo"]] = (Y - self.y_des).ravel()
        ggl = None
        if self.stabilized:
            nu_ = z["nu"]
            c[self.row["servo_v"]] = (np.einsum("kij,kj->ki", Jy, z["v"]) - self.yd_des).ravel()
            c[self.row["start_nu"]] = nu_[0]
            ggl = np.einsum("kij,ki->kj", Jy[1:], nu_[1:])  # J_y(q_{k+1})ᵀ ν_{k+1}
        c[self.row["ga"]] = self._ga_residual(z, ggl).ravel()
        if "rest_start" in self.row:
            c[self.row["rest_start"]] = z["v"][0, self.rest_v]
        if "rest_end" in self.row:
            c[self.row["rest_end"]] = z["v"][-1, self.rest_v]
        if not jacobian:
            return c, None
        P = self.jac
        P.data[P.slices["dyn_q"]] = dq.ravel()
        P.data[P.slices["dyn_v"]] = dv.ravel()
        P.data[P.slices["dyn_qdd"]] = Mm.ravel()
        P.data[P.slices["servo_q"]] = Jy.ravel()
        if m:
            P.data[P.slices["dyn_lam"]] = BT.ravel()
            P.data[P.slices["clos_q"]] = BT.transpose(0, 2, 1).ravel()
            if "start_clos" in self.row:
                # ∂(B v)/∂q: row i is (∇²Φ_i v)ᵀ
                q0, v0 = z["q"][0], z["v"][0]
                eye = np.eye(m)
                dBv = np.array([sys.closure_force_derivative(q0, eye[i]) @ v0 for i in range(m)])
                P.data[P.slices["start_clos_v"]] = BT[0].T.ravel()
                P.data[P.slices["start_clos_q"]] = dBv.ravel()
        if self.stabilized:
            dJv = np.empty((N, self.ny, nv))
            Hnu = np.empty((N, nv, nv))
            for k in range(N):
                dJv[k], Hnu[k] = _output_second_derivatives(sys, z["q"][k], z["v"][k], z["nu"][k])
            P.data[P.slices["servo_v_v"]] = Jy.ravel()
            P.data[P.slices["servo_v_q"]] = dJv.ravel()
            P.data[P.slices["ga_q_nu1"]] = (-Jy[1:].transpose(0, 2, 1)).ravel()
        if not self.euclidean or self.stabilized:
            J0 = np.empty((N - 1, nv, nv))
            J1 = np.empty((N - 1, nv, nv))
            if self.euclidean:
                J0[:] = -np.eye(nv)
                J1[:] = np.eye(nv)
            else:
                for k in range(N - 1):
                    J0[k] = pin.dDifference(sys.model, z["q"][k], z["q"][k + 1], pin.ARG0)
                    J1[k] = pin.dDifference(sys.model, z["q"][k], z["q"][k + 1], pin.ARG1)
            if self.stabilized:
                J1 -= Hnu[1:]  # ∂(J_yᵀ ν)/∂q at q_{k+1}
            P.data[P.slices["ga_q0"]] = J0.ravel()
            P.data[P.slices["ga_q1"]] = J1.ravel()
        return c, P.matrix()

    def _ga_residual(self, z, ggl: np.ndarray | None = None) -> np.ndarray:
        s = self.options.scheme
        h = self.hk[:, None]
        q, v, qdd, a = z["q"], z["v"], z["qdd"], z["a"]
        g = self.gamma_k[:, None]
        rv = v[1:] - v[:-1] - (1 - g) * h * a[:-1] - g * h * a[1:]
        if self.euclidean:
            dq = q[1:] - q[:-1]
        else:
            dq = np.array([pin.difference(self.system.model, q[k], q[k + 1]) for k in range(self.N - 1)])
        rq = dq - h * v[:-1] - (0.5 - s.beta) * h**2 * a[:-1] - s.beta * h**2 * a[1:]
        if ggl is not None:
            rq = rq - ggl
        ra = (1 - s.alpha_m) * a[1:] + s.alpha_m * a[:-1] - (1 - s.alpha_f) * qdd[1:] - s.alpha_f * qdd[:-1]
        return np.stack([rv, rq, ra], axis=1)  # (N-1, 3, nv)

    def constraints_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csc_matrix]:
        """``c(x)`` and its sparse Jacobian ``∂c/∂x`` (n_eq, n) in the fixed pattern."""
        return self._evaluate(x, jacobian=True)

    def _jacobian_setup(self) -> None:
        N, nv, ny = self.N, self.nv, self.ny
        s = self.options.scheme
        h = self.hk[:, None]  # (N-1, 1): the generalized-alpha entries of interval k
        g = self.gamma_k[:, None]
        P = _Pattern((self.n_eq, self.n))
        ar = np.arange
        const: dict[str, np.ndarray] = {}
        if self.options.consistent_start:
            r0 = self.row["start"].start + ar(nv)
            P.add("start_a", r0, self.off["a"] + ar(nv))
            P.add("start_qdd", r0, self.off["qdd"] + ar(nv))
            const["start_a"] = np.ones(nv)
            const["start_qdd"] = -np.ones(nv)
        rd = self.row["dyn"].start + (ar(N)[:, None] * nv + ar(nv)[None, :])  # (N, nv)
        for name, blk in (("dyn_q", "q"), ("dyn_v", "v"), ("dyn_qdd", "qdd")):
            P.add(name, rd[:, :, None], self.cols(blk, nv)[:, None, :])
        Ai, Aj = np.nonzero(self.system.A)
        if len(Ai):
            P.add("dyn_u", rd[:, Ai], self.cols("u", self.nu)[:, Aj])
            const["dyn_u"] = np.tile(-self.system.A[Ai, Aj], N)
        rs = self.row["servo"].start + (ar(N)[:, None] * ny + ar(ny)[None, :])
        P.add("servo_q", rs[:, :, None], self.cols("q", nv)[:, None, :])
        if self.stabilized:
            rsv = self.row["servo_v"].start + (ar(N)[:, None] * ny + ar(ny)[None, :])
            P.add("servo_v_q", rsv[:, :, None], self.cols("q", nv)[:, None, :])
            P.add("servo_v_v", rsv[:, :, None], self.cols("v", nv)[:, None, :])
            r0 = self.row["start_nu"].start + ar(ny)
            P.add("start_nu", r0, self.cols("nu", ny)[0])
            const["start_nu"] = np.ones(ny)
        if self.m:
            m = self.m
            P.add("dyn_lam", rd[:, :, None], self.cols("lam", m)[:, None, :])
            rc = self.row["clos"].start + (ar(N)[:, None] * m + ar(m)[None, :])
            P.add("clos_q", rc[:, :, None], self.cols("q", nv)[:, None, :])
            if "start_clos" in self.row:
                r0 = self.row["start_clos"].start + ar(m)
                P.add("start_clos_v", r0[:, None], self.cols("v", nv)[0][None, :])
                P.add("start_clos_q", r0[:, None], self.cols("q", nv)[0][None, :])
        # generalized-alpha rows: (N-1, 3, nv)
        rg = self.row["ga"].start + (
            ar(N - 1)[:, None, None] * 3 * nv + ar(3)[None, :, None] * nv + ar(nv)[None, None, :]
        )
        rv, rq, ra = rg[:, 0], rg[:, 1], rg[:, 2]
        c0 = lambda b: self.cols(b, nv)[:-1]  # noqa: E731
        c1 = lambda b: self.cols(b, nv)[1:]  # noqa: E731
        entries = [
            ("ga_v_v1", rv, c1("v"), 1.0),
            ("ga_v_v0", rv, c0("v"), -1.0),
            ("ga_v_a0", rv, c0("a"), -(1 - g) * h),
            ("ga_v_a1", rv, c1("a"), -g * h),
            ("ga_q_v0", rq, c0("v"), -h),
            ("ga_q_a0", rq, c0("a"), -(0.5 - s.beta) * h**2),
            ("ga_q_a1", rq, c1("a"), -s.beta * h**2),
            ("ga_a_a1", ra, c1("a"), 1 - s.alpha_m),
            ("ga_a_a0", ra, c0("a"), s.alpha_m),
            ("ga_a_qdd1", ra, c1("qdd"), -(1 - s.alpha_f)),
            ("ga_a_qdd0", ra, c0("qdd"), -s.alpha_f),
        ]
        if self.euclidean and not self.stabilized:
            entries += [("ga_q1", rq, c1("q"), 1.0), ("ga_q0", rq, c0("q"), -1.0)]
        else:
            P.add("ga_q0", rq[:, :, None], c0("q")[:, None, :])
            P.add("ga_q1", rq[:, :, None], c1("q")[:, None, :])
        if self.stabilized:
            P.add("ga_q_nu1", rq[:, :, None], self.cols("nu", ny)[1:, None, :])
        for key, node in (("rest_start", 0), ("rest_end", N - 1)):
            if key in self.row:
                entries.append(
                    (
                        key,
                        self.row[key].start + ar(len(self.rest_v)),
                        self.cols("v", nv)[node, self.rest_v],
                        1.0,
                    )
                )
        for name, rows, cols, val in entries:
            P.add(name, rows, cols)
            const[name] = np.broadcast_to(val, rows.shape).ravel()
        P.finalize()
        for name, val in const.items():
            P.data[P.slices[name]] = np.asarray(val).ravel()
        self.jac = P

    # ------------------------------------------------------------ Hessian
    def _hessian_setup(self) -> None:
        self._hess: dict[str, _Pattern] = {}
        self.hess = self._hessian_pattern(self.options.hessian)

    @property
    def exact_hessian_available(self) -> bool:
        """Whether :meth:`lagrangian_hessian` can give the constraint curvature (not with
        the stabilized servo constraints)."""
        return not self.stabilized

    def _hessian_pattern(self, model: str) -> _Pattern:
        """The fixed sparsity pattern of the Hessian model ``model`` (built once each)."""
        if model in self._hess:
            return self._hess[model]
        nv, nu = self.nv, self.nu
        P = _Pattern((self.n, self.n))
        if model == "exact":
            blk = np.concatenate([self.cols("q", nv), self.cols("v", nv), self.cols("qdd", nv)], axis=1)
            P.add("node", blk[:, :, None], blk[:, None, :])
        else:
            P.add("node", self.cols("q", nv), self.cols("q", nv))
        P.add("u", self.cols("u", nu), self.cols("u", nu))
        if len(self.massless) and model != "exact":
            c = self.cols("qdd", nv)[:, self.massless]
            P.add("qdd_reg", c, c)
        if self.m:
            P.add("lam", self.cols("lam", self.m), self.cols("lam", self.m))
        P.finalize()
        self._hess[model] = P
        return P

    def lagrangian_hessian(self, x: np.ndarray, y: np.ndarray, model: str | None = None) -> sp.csc_matrix:
        """``∇²(f + yᵀ c)`` (objective exact; constraint curvature when the Hessian model is
        ``"exact"``), per-node blocks convexified when ``convexify``. Shape (n, n).

        ``model`` overrides ``options.hessian`` for this call (the SQP switches to the
        exact model when Gauss–Newton stalls); each model has its own fixed pattern."""
        sys = self.system
        N, nv = self.N, self.nv
        model = self.options.hessian if model is None else model
        if model not in HESSIANS:
            raise ConfigError(
                f"got {model!r}", field="solver.hessian", expected="one of " + ", ".join(HESSIANS)
            )
        if model == "exact" and not self.exact_hessian_available:
            raise ConfigError(
                "the stabilized servo constraints have no exact Hessian here",
                field="scheme.stabilized",
                expected="false, or solver.hessian: gauss-newton",
            )
        z = self.split(x)
        wt = self.node_weight
        P = self._hessian_pattern(model)
        hq = 2 * wt[:, None] * self.wq[None, :]  # (N, nv)
        if model == "exact":
            mu = y[self.row["dyn"]].reshape(N, nv)
            nu_ = y[self.row["servo"]].reshape(N, self.ny)
            B = np.empty((N, 3 * nv, 3 * nv))
            for k in range(N):
                qk = z["q"][k]
                B[k] = sys.dynamics_hessian(qk, z["v"][k], z["qdd"][k], mu[k])
                B[k, :nv, :nv] += sys.output_hessian(qk, nu_[k])
            idx = np.arange(nv)
            B[:, idx, idx] += hq
            if len(self.massless):
                ii = 2 * nv + self.massless
                B[:, ii, ii] += 2 * self.reg_weight[:, None] * self.options.control_regularization
            if self.options.convexify:
                B = _clip_psd(B)
            P.data[P.slices["node"]] = B.ravel()
        else:
            P.data[P.slices["node"]] = hq.ravel()
        P.data[P.slices["u"]] = (2 * self._u_weights()).ravel()
        if "qdd_reg" in P.slices:
            P.data[P.slices["qdd_reg"]] = (
                2
                * self.reg_weight[:, None]
                * self.options.control_regularization
                * np.ones(len(self.massless))
            ).ravel()
        if self.m:
            P.data[P.slices["lam"]] = (
                2 * self.reg_weight[:, None] * self.options.multiplier_regularization * np.ones(self.m)
            ).ravel()
        return P.matrix()


def _output_second_derivatives(
    sys, q: np.ndarray, v: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``∂(J_y v)/∂q`` (ny, nv) and ``Σ w_i ∇²y_i`` (nv, nv): the system's own one-pass
    method when it has one, else from its output Hessians (``∇²y_i v`` row by row)."""
    if hasattr(sys, "output_second_derivatives"):
        return sys.output_second_derivatives(q, v, w)
    eye = np.eye(sys.ny)
    dJv = np.array([sys.output_hessian(q, eye[i]) @ v for i in range(sys.ny)])
    return dJv.reshape(sys.ny, sys.nv), sys.output_hessian(q, w)


def check_counts(system, objectives=None) -> None:
    """Check the counts of a servo-constraint problem (raises :class:`CountError`).

    With r velocity coordinates, m closure rows, s servo components and n_u actuators:
    the outputs and closures must leave the coordinates free (r − m − s ≥ 0); the servo
    constraints need as many actuators as components (n_u ≥ s; the closure rows bring
    their own multipliers λ). More actuators than components (redundant actuation)
    leaves n_u − s directions of ``u`` free: when ``objectives`` is given it must weigh
    them (a ``control_effort`` term on every actuator, or a ``posture`` /
    ``joint_motion`` term on every actuated joint).
    """
    from ffplanner.errors import CountError

    r, m, s, nu = system.nv, system.nlam, system.ny, system.nu
    counts = dict(
        actuators=nu,
        outputs=s,
        closures=m,
        coordinates=r,
        file=getattr(system, "source", None),
        field="outputs",
    )
    if r - m - s < 0:
        raise CountError(
            f"the outputs and loop closures over-constrain the coordinates: r − m − s = "
            f"{r} − {m} − {s} = {r - m - s} < 0 (coordinates − closure rows − servo rows)",
            fix="expected at most r − m servo components: remove output components or closures",
            **counts,
        )
    if nu < s:
        raise CountError(
            f"{s} output components but only {nu} actuators: each servo component needs an actuator",
            fix=f"remove {s - nu} output component(s) or actuate {s - nu} more joint(s)",
            **counts,
        )
    if nu > s and objectives is not None and not _regularizes(system, objectives):
        raise CountError(
            f"redundant actuation: {nu} actuators for {s} output components "
            f"({m} closure rows) leave {nu - s} direction(s) of the controls free, and no "
            "objective term weighs them",
            fix="add {type: control_effort, weight: 1.0e-4} to the task's 'objective' "
            "(in Python also ffplanner.problem.objectives.Posture), or remove actuators (lock "
            "joints with 'locked:' in system.yaml)",
            **counts,
        )


def _regularizes(system, objectives) -> bool:
    """Whether the objective weighs every actuator's control or every actuated joint."""
    wu, wq = np.zeros(system.nu), np.zeros(system.nv)
    for term in objectives:
        for block, idx, w in term.weights(system):
            (wu if block == "u" else wq)[idx] += w
    return bool(np.all(wu > 0) or np.all(wq[system.actuated_v] > 0))


def _clip_psd(B: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Project each symmetric block of the stack ``B`` onto ``{λ ≥ floor}``."""
    w, V = np.linalg.eigh(B)
    if np.all(w >= floor):
        return B
    w = np.maximum(w, floor)
    return np.einsum("kij,kj,klj->kil", V, w, V)


def transcribe(problem, options: TranscriptionOptions | None = None) -> NLP:
    """Build the sparse NLP of ``problem`` with the given transcription options."""
    return NLP(problem, options or TranscriptionOptions())
