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
built once (:class:`NLP`); each evaluation only fills value arrays. The rows are
evaluated block by block (dynamics and closures, servo constraints, the scheme's rows)
and the objective by its own object; :mod:`~ffplanner.transcription.layout` says where
the unknowns and rows are.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ffplanner.analysis.zero_dynamics import HorizonAdvice
from ffplanner.errors import ConfigError
from ffplanner.model.digest import model_digest
from ffplanner.transcription.cost import Cost
from ffplanner.transcription.data import NLPData
from ffplanner.transcription.layout import NodeLayout, RowLayout
from ffplanner.transcription.pattern import Pattern
from ffplanner.transcription.rows_dynamics import DynamicsRows
from ffplanner.transcription.rows_rest import rest_rows
from ffplanner.transcription.rows_scheme import SchemeRows
from ffplanner.transcription.rows_servo import ServoRows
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
        acceleration_regularization: ``ε_a`` of the term ``ε_a Σ h ‖qdd‖²`` [s³] on every
            coordinate, for well-posedness too: on lightly damped elastic chains the
            free start and end states along the fast zero-dynamics modes are otherwise
            nearly flat for the objective, and the SQP's steps along them huge
            (docs/solver.md); J is reported without it.
        hessian: ``"gauss-newton"`` (the objective's exact Hessian, constraint curvature
            left out: on the reference cases it converges in as many iterations as the
            full one, at a third of the cost) or ``"exact"`` (plus the curvature of the
            dynamics and the servo constraints weighted by their multipliers).
        convexify: clip negative eigenvalues of each node's Hessian block (needed by the
            ProxSuite backend with ``hessian="exact"``; the KKT backend does not need it).
        stabilized: servo constraints at position and velocity level with the GGL
            correction in the position update (see the module docstring; its effect on
            the serial case is measured in docs/verification.md).
    """

    scheme: GeneralizedAlpha = field(default_factory=GeneralizedAlpha)
    consistent_start: bool = True
    control_regularization: float = 1e-8
    acceleration_regularization: float = 1e-8
    multiplier_regularization: float = 1e-6
    hessian: str = "gauss-newton"
    convexify: bool = False
    stabilized: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, GeneralizedAlpha):
            raise ConfigError("scheme must be a GeneralizedAlpha", field="scheme")
        for name, value in (
            ("control", self.control_regularization),
            ("acceleration", self.acceleration_regularization),
        ):
            if not value >= 0:
                raise ConfigError(f"got {value!r}", field=f"regularization.{name}", expected="a number >= 0")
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


class NLP:
    """The transcribed problem: ``min f(x)  s.t.  c(x) = 0,  l ≤ C x ≤ u``.

    Build it with :func:`transcribe`. The iterate ``x`` is a flat vector of length
    ``n_store`` (``q`` with ``nq`` entries per node); steps ``d`` have length ``n``
    (tangent coordinates). For Euclidean models both coincide. :attr:`layout` says
    where each node's unknowns are, :attr:`rows` where each block's rows are; the
    rows themselves are evaluated block by block (:mod:`~ffplanner.transcription.rows_dynamics`,
    :mod:`~ffplanner.transcription.rows_servo`, :mod:`~ffplanner.transcription.rows_scheme`)
    and the objective by :class:`~ffplanner.transcription.cost.Cost`; evaluations write
    into an :class:`~ffplanner.transcription.data.NLPData` (:meth:`create_data`).
    """

    def __init__(self, problem, options: TranscriptionOptions) -> None:
        self.problem = problem
        self.options = options
        self.system = system = problem.system
        self.horizon = hz = problem.reference.horizon
        self.N = N = hz.nodes
        self.t = hz.times
        self.hk = np.diff(self.t)  # the step of every interval [s] (non-uniform grids)
        self.h = hz.step  # the mean step [s] (the step of a uniform grid)
        # γ of every interval: constant on uniform grids, adapted where the step changes
        self.gamma_k = options.scheme.gammas(self.hk)
        self.y_des, self.yd_des, self.ydd_des = problem.reference(self.t)
        if self.y_des.shape[1] != system.ny:
            raise ConfigError(
                f"the paths give {self.y_des.shape[1]} output components, the system has {system.ny}",
                field="paths",
            )
        nq, nv, m, nu, ny = system.nq, system.nv, system.nlam, system.nu, system.ny
        if m == 0:  # with closures, the guess first checks them for redundancy
            check_counts(system)
        self.nq, self.nv, self.m, self.nu, self.ny = nq, nv, m, nu, ny
        self.stabilized = options.stabilized
        self.nggl = ny if self.stabilized else 0  # GGL multipliers ν per node
        self.euclidean = system.is_euclidean
        self.layout = NodeLayout(N, nq, nv, m, nu, self.nggl, self.euclidean, system.model)
        self.nx, self.nxs = self.layout.nx, self.layout.nxs
        self.n, self.n_store = self.layout.n, self.layout.n_store
        # coordinates without inertia (the joint coordinates of the absolute formulation):
        # their generalized-alpha velocity/acceleration modes are seen by nothing else
        self.massless = np.asarray(system.massless_v, dtype=int)
        # the zero-dynamics advice on the pre/post-actuation, set by the planner
        self.horizon_advice: HorizonAdvice | None = None
        # the model's values, digested: the QP backends' basis refusals hold per model
        self.model_digest = model_digest(system)
        self.cost = Cost(
            system,
            problem.objectives,
            self.layout,
            self.hk,
            options.control_regularization,
            options.multiplier_regularization,
            self.massless,
            options.acceleration_regularization,
        )
        self._rows_setup()
        self.dynamics = DynamicsRows(system, self.layout, self.rows, self.stabilized)
        self.servo = ServoRows(system, self.layout, self.rows, self.y_des, self.yd_des, self.stabilized)
        self.scheme_rows = SchemeRows(
            system,
            self.layout,
            self.rows,
            options.scheme,
            self.hk,
            self.gamma_k,
            self.rest_v,
            self.stabilized,
        )
        self._jacobian_setup()
        self._hess: dict[str, Pattern] = {}
        self.hess = self._hessian_pattern(options.hessian)
        self.data = self.create_data()
        from ffplanner.problem.limits import inequality_rows

        self.inequalities = inequality_rows(self, problem.limits)
        self.n_in = self.inequalities.n_in
        self.C = self.inequalities.C
        self.C_store = self.inequalities.store_matrix
        self.lower = self.inequalities.lower
        self.upper = self.inequalities.upper

    # ------------------------------------------------------------- layout
    @property
    def var_node(self) -> np.ndarray:
        """Node index of every tangent variable, shape (n,)."""
        return self.layout.var_node

    @property
    def row_node(self) -> np.ndarray:
        """Node index of every equality row, shape (n_eq,) (interval k → node k)."""
        return self.rows.node

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Views ``q (N, nq), v, qdd, a (N, nv), lam (N, m), u (N, nu), nu (N, ny or 0)``
        into ``x`` (:meth:`NodeLayout.split`)."""
        return self.layout.split(x)

    def join(self, q, v, qdd, a, lam, u, ggl=None) -> np.ndarray:
        """Flat iterate from the per-node arrays (``ggl`` zero when not given)."""
        return self.layout.join(q, v, qdd, a, lam, u, ggl)

    def retract(self, x: np.ndarray, d: np.ndarray, alpha: float = 1.0) -> np.ndarray:
        """``x ⊕ α d``: additive except for ``q``, which is integrated on the configuration manifold."""
        return self.layout.retract(x, d, alpha)

    def create_data(self) -> NLPData:
        """Fresh evaluation buffers (the NLP's own calls use :attr:`data`)."""
        return NLPData.allocate(self.N, self.nv, self.ny, self.m, self.stabilized, self.jac.data)

    # ---------------------------------------------------------- objective
    @property
    def wq(self) -> np.ndarray:
        """The objective's weights of the squared elastic displacements (nv,)."""
        return self.cost.wq

    @property
    def wu(self) -> np.ndarray:
        """The objective's weights of the squared controls (nu,)."""
        return self.cost.wu

    @property
    def node_weight(self) -> np.ndarray:
        """Quadrature weight of each node in Eq. (11) [s], shape (N,)."""
        return self.cost.node_weight

    @property
    def reg_weight(self) -> np.ndarray:
        """Weight of each node in the regularization sums [s], shape (N,)."""
        return self.cost.reg_weight

    def objective(self, x: np.ndarray, regularized: bool = True) -> float:
        """``J = Σ_{k<N} h (Σ w_q e² + Σ w_u u²)`` [+ ``ε Σ h ‖u‖²`` when ``regularized``]."""
        return self.cost.value(self.split(x), regularized)

    def objective_gradient(self, x: np.ndarray) -> np.ndarray:
        """``∇f(x)`` over the tangent unknowns, shape (n,)."""
        return self.cost.gradient(self.split(x))

    # -------------------------------------------------------- constraints
    def _rows_setup(self) -> None:
        N, nv, ny, m = self.N, self.nv, self.ny, self.m
        R = RowLayout(N)
        if self.options.consistent_start:
            R.add("start", "first", nv)
        R.add("dyn", "node", nv)
        R.add("servo", "node", ny)
        if m:  # loop closures Φ(q_k) = 0, Eq. (2)
            R.add("clos", "node", m)
        R.add("ga", "interval", 3 * nv)
        if self.stabilized:  # J_y(q_k) v_k = ẏ_d(t_k), and ν_1 = 0 (no update uses it)
            R.add("servo_v", "node", ny)
            R.add("start_ggl", "first", ny)
        rest = self.problem.rest
        # rest rows: the velocities in self.rest_v[0] vanish at node 1, those in
        # self.rest_v[1] at node N (less the rows other blocks imply: rows_rest)
        yd = self.yd_des
        seed = self.problem.seed
        chosen = rest_rows(self.system, rest, self.stabilized, yd[0], yd[-1], seed)
        self.rest_v = (chosen.start, chosen.end)
        all_at_rest = chosen.all_at_start
        if m and self.options.consistent_start and not all_at_rest:
            # consistent DAE start: the velocity-level closure B(q_1) v_1 = 0 (without it
            # the generalized-alpha velocities drift off the constraint at O(h)); with
            # every velocity at rest there it holds already, and its rows would repeat m
            # of theirs (the four-bar with rest at the start: max_iterations)
            R.add("start_clos", "first", m)
        if rest.start:
            R.add("rest_start", "first", len(self.rest_v[0]))
        if rest.end:
            R.add("rest_end", "last", len(self.rest_v[1]))
        self.rows = R
        self.row = R.slices
        self.n_eq = R.n_eq

    def _jacobian_setup(self) -> None:
        P = Pattern((self.n_eq, self.n))
        const: dict[str, np.ndarray] = {}
        self.dynamics.pattern(P, const)
        self.servo.pattern(P, const)
        self.scheme_rows.pattern(P, const)
        P.finalize()
        for name, val in const.items():
            P.data[P.slices[name]] = np.asarray(val).ravel()
        self.jac = P

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """The equality-constraint vector ``c(x)``, shape (n_eq,)."""
        return self.evaluate(x, jacobian=False)[0]

    def constraints_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csc_matrix]:
        """``c(x)`` and its sparse Jacobian ``∂c/∂x`` (n_eq, n) in the fixed pattern."""
        c, J = self.evaluate(x, jacobian=True)
        assert J is not None
        return c, J

    def evaluate(
        self, x: np.ndarray, jacobian: bool = True, data: NLPData | None = None
    ) -> tuple[np.ndarray, sp.csc_matrix | None]:
        """``c(x)`` and (with ``jacobian``) ``∂c/∂x``, written through ``data`` (default:
        the NLP's own buffers); every block writes its rows."""
        data = self.data if data is None else data
        z = self.split(x)
        c = np.full(self.n_eq, np.nan)
        self.dynamics.evaluate(z, data, jacobian)
        self.dynamics.residual(z, data, c)
        self.servo.residual(z, data, c)
        self.scheme_rows.residual(z, data, c, self.servo.ggl(z, data), x)
        if not jacobian:
            return c, None
        P = self.jac
        self.dynamics.jacobian(z, data, P)
        self.servo.jacobian(z, data, P)
        self.scheme_rows.jacobian(z, data, P)
        return c, P.matrix(data.jac)

    # ------------------------------------------------------------ Hessian
    @property
    def exact_hessian_available(self) -> bool:
        """Whether :meth:`lagrangian_hessian` can give the constraint curvature (not with
        the stabilized servo constraints)."""
        return not self.stabilized

    def _hessian_pattern(self, model: str) -> Pattern:
        """The fixed sparsity pattern of the Hessian model ``model`` (built once each)."""
        if model in self._hess:
            return self._hess[model]
        L = self.layout
        nv = self.nv
        P = Pattern((self.n, self.n))
        if model == "exact":
            blk = np.concatenate([L.cols("q", nv), L.cols("v"), L.cols("qdd")], axis=1)
            P.add("node", blk[:, :, None], blk[:, None, :])
        else:
            P.add("node", L.cols("q", nv), L.cols("q", nv))
        self.cost.add_diagonal(P, exact=model == "exact")
        P.finalize()
        self._hess[model] = P
        return P

    def lagrangian_hessian(self, x: np.ndarray, y: np.ndarray, model: str | None = None) -> sp.csc_matrix:
        """``∇²(f + yᵀ c)`` (objective exact; constraint curvature when the Hessian model is
        ``"exact"``), per-node blocks convexified when ``convexify``. Shape (n, n).

        ``model`` overrides ``options.hessian`` for this call (the SQP switches to the
        exact model when Gauss–Newton stalls); each model has its own fixed pattern."""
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
        P = self._hessian_pattern(model)
        values = np.empty(P.nnz)
        hq = self.cost.q_curvature()  # (N, nv)
        if model == "exact":
            z = self.split(x)
            B = self.dynamics.curvature(z, y[self.row["dyn"]].reshape(N, nv))
            B[:, :nv, :nv] += self.servo.curvature(z, y[self.row["servo"]].reshape(N, self.ny))
            idx = np.arange(nv)
            B[:, idx, idx] += hq
            if len(self.cost.qdd_reg):
                ii = 2 * nv + self.cost.qdd_reg
                B[:, ii, ii] += self.cost.qdd_curvature()
            if self.options.convexify:
                B = _clip_psd(B)
            values[P.slices["node"]] = B.ravel()
        else:
            values[P.slices["node"]] = hq.ravel()
        self.cost.fill_diagonal(P, values)
        return P.matrix(values)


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
        file=system.source,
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
            fix="add {type: control_effort, weight: 1.0e-4} and, on an open chain, "
            "{type: posture, weight: 1.0, reference: seed} to the task's 'objective', or "
            "remove actuators (lock joints with 'locked:' in system.yaml)",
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
