"""Stable inversion: the classical reference for the planner (paper Fig. 8, Refs. [11, 22]).

An independent code path — nothing of the transcription, the generalized-α scheme or
the SQP is used. For a minimal-coordinate system with as many actuators as outputs
(``nu = ny``, the actuated rows of ``A`` invertible) and the remaining passive
coordinates ``β`` (``n_p = nv - nu``), the outputs are prescribed, ``y(q) = y_d(t)``:

- the actuated coordinates follow from ``y_d(t)`` and ``β`` by inverse kinematics
  (Newton on ``y(q_a, β) = y_d``, started on the rigid branch of the task's seed);
- their derivatives by the implicit function theorem:
  ``v_a = J_a⁻¹ (ẏ_d − J_β β̇)``, ``qdd = w + P β̈`` with
  ``w_a = J_a⁻¹ (ÿ_d − J̇ v)``, ``P_a = −J_a⁻¹ J_β``, ``P_β = I``;
- the passive rows of the equations of motion (no control acts there) give the
  internal dynamics ``(M_β· P) β̈ = −(M_β· w + n_β)``, with ``n = RNEA(q, v, 0) + K (q −
  q_rest) + D v`` (Pinocchio's CRBA and RNEA, springs and dampers added here);
- the controls follow from the actuated rows: ``A_a u = (M qdd + n)_a``.

The bounded, non-causal solution is the two-point boundary-value problem on the
planner's horizon ``[0, T]`` (SciPy ``solve_bvp``) with the stable-inversion boundary
conditions from the internal dynamics linearized at the initial and final
equilibria ``z* = (β*, 0)`` (``y_d`` at rest there): at ``t = 0`` the state lies on
the unstable manifold (no component along the stable eigenvectors), at ``t = T`` on
the stable manifold (no component along the unstable ones). Units are SI.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_bvp

from ffplanner.errors import FFPlannerError
from ffplanner.model.urdf_model import with_joint_values

_log = logging.getLogger(__name__)


class InternalDynamics:
    """The internal dynamics of the passive coordinates with the outputs prescribed.

    Args:
        problem: a :class:`~ffplanner.problem.task.Problem` (system, reference, seed).
        branch_samples: samples of the rigid inverse-kinematics branch over ``[0, T]``
            (start values for the Newton iterations).

    Raises:
        FFPlannerError: the system is not of the supported kind (closed loops,
            non-Euclidean coordinates, ``nu != ny``, singular ``A_a``).
    """

    def __init__(self, problem, branch_samples: int = 801) -> None:
        system = problem.system
        if system.nlam:
            raise FFPlannerError("stable inversion needs minimal coordinates (no loop closures)")
        if not system.is_euclidean:
            raise FFPlannerError("stable inversion supports Euclidean coordinates (nq == nv) only")
        if system.nu != system.ny or system.nu + len(system.passive_v) != system.nv:
            raise FFPlannerError(
                f"stable inversion needs as many outputs as actuators and one passive "
                f"coordinate per output deficiency; got nu = {system.nu}, ny = {system.ny}, "
                f"n_passive = {len(system.passive_v)}, nv = {system.nv}"
            )
        self.system = system
        self.model = system.model
        self.data = self.model.createData()
        self.reference = problem.reference
        self.T = float(problem.reference.horizon.duration)
        self.a = np.asarray(system.actuated_v, dtype=int)
        self.p = np.asarray(system.passive_v, dtype=int)
        self.np = len(self.p)
        self.Aa = system.A[self.a, :]
        if abs(np.linalg.det(self.Aa)) < 1e-12:
            raise FFPlannerError("stable inversion needs the actuated rows of A to be invertible")
        self._cache: dict[float, np.ndarray] = {}
        self._branch_t = np.linspace(0.0, self.T, branch_samples)
        self._branch_q = self._rigid_branch(problem.seed)

    # ------------------------------------------------------------ kinematics
    def _rigid_branch(self, seed: dict[str, float]) -> np.ndarray:
        q = with_joint_values(self.model, self.system.q_rest, seed or {})
        yd = self.reference(self._branch_t)[0]
        out = np.empty((len(self._branch_t), self.system.nq))
        for i in range(len(self._branch_t)):
            q = self._newton(q, yd[i], damped=True)
            out[i] = q
        return out

    def _newton(
        self, q: np.ndarray, y_target: np.ndarray, damped: bool = False, iters: int = 60, tol: float = 1e-13
    ) -> np.ndarray:
        q = q.copy()
        for _ in range(iters):
            y, J = self.system.output_and_jacobian(q)
            err = y_target - y
            if np.max(np.abs(err)) < tol:
                return q
            Ja = J[:, self.a]
            if damped:
                lam = 1e-10 + 1e-3 * float(err @ err)
                step = Ja.T @ np.linalg.solve(Ja @ Ja.T + lam * np.eye(len(err)), err)
                nrm = np.linalg.norm(step)
                if nrm > 0.5:
                    step *= 0.5 / nrm
            else:
                step = np.linalg.solve(Ja, err)
            q[self.a] += step
        y = self.system.output(q)
        if np.max(np.abs(y_target - y)) > 1e-9:
            raise FFPlannerError(
                f"stable inversion: inverse kinematics failed (residual {np.max(np.abs(y_target - y)):.3e} m)"
            )
        return q

    def configuration(self, t: float, beta: np.ndarray, y_d: np.ndarray | None = None) -> np.ndarray:
        """``q`` with ``q_β = beta`` and ``y(q) = y_d(t)`` on the task's branch, (nq,).

        Newton starts from the last solution found at the same ``t`` (the BVP solver
        revisits its mesh points), else from the rigid branch."""
        if y_d is None:
            y_d = self.reference(np.array([t]))[0][0]
        q0 = self._cache.get(t)
        if q0 is None:
            q0 = np.array([np.interp(t, self._branch_t, self._branch_q[:, j]) for j in range(self.system.nq)])
        else:
            q0 = q0.copy()
        q0[self.p] = beta
        q = self._newton(q0, y_d)
        if len(self._cache) > 200000:
            self._cache.clear()
        self._cache[t] = q
        return q

    def _terms(self, t: float, beta: np.ndarray, dbeta: np.ndarray, ref=None):
        """``q, v, w, P, M, n`` at ``(t, β, β̇)`` (see the module docstring); ``ref`` is
        ``(y_d, ẏ_d, ÿ_d)`` at ``t`` if already known."""
        system = self.system
        if ref is None:
            ref = tuple(x[0] for x in self.reference(np.array([t])))
        y_d, yd_d, ydd_d = ref
        q = self.configuration(t, beta, y_d)
        _, J = system.output_and_jacobian(q)
        Ja, Jp = J[:, self.a], J[:, self.p]
        v = np.zeros(system.nv)
        v[self.p] = dbeta
        v[self.a] = np.linalg.solve(Ja, yd_d - Jp @ dbeta)
        drift = system.frame_velocity_drift(q, v)
        w = np.zeros(system.nv)
        w[self.a] = np.linalg.solve(Ja, ydd_d - drift)
        P = np.zeros((system.nv, self.np))
        P[self.a] = -np.linalg.solve(Ja, Jp)
        P[self.p] = np.eye(self.np)
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        n = (
            pin.rnea(self.model, self.data, q, v, np.zeros(system.nv))
            + system.K * (q - system.q_rest)
            + system.D * v
        )
        return q, v, w, P, M, n

    def acceleration(self, t: float, beta: np.ndarray, dbeta: np.ndarray, ref=None) -> np.ndarray:
        """``β̈`` of the internal dynamics [rad/s² or m/s²], shape (n_p,)."""
        _, _, w, P, M, n = self._terms(t, beta, dbeta, ref)
        Mp = M[self.p]
        return np.linalg.solve(Mp @ P, -(Mp @ w + n[self.p]))

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        """First-order form ``ż = (β̇, β̈)`` for ``z = (β, β̇)``, shape (2 n_p,)."""
        beta, dbeta = z[: self.np], z[self.np :]
        return np.concatenate([dbeta, self.acceleration(t, beta, dbeta)])

    def rhs_many(self, x: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """:meth:`rhs` at times ``x`` (m,) and states ``Z`` (2 n_p, m), one reference call."""
        yd, ydd, yddd = self.reference(x)
        out = np.empty_like(Z)
        n = self.np
        for i, xi in enumerate(x):
            out[:n, i] = Z[n:, i]
            out[n:, i] = self.acceleration(float(xi), Z[:n, i], Z[n:, i], (yd[i], ydd[i], yddd[i]))
        return out

    def full_state(self, t: float, beta: np.ndarray, dbeta: np.ndarray):
        """``(q, v, qdd, u)`` of the whole machine at ``(t, β, β̇)``."""
        q, v, w, P, M, n = self._terms(t, beta, dbeta)
        Mp = M[self.p]
        ddbeta = np.linalg.solve(Mp @ P, -(Mp @ w + n[self.p]))
        qdd = w + P @ ddbeta
        u = np.linalg.solve(self.Aa, (M @ qdd + n)[self.a])
        return q, v, qdd, u

    # ------------------------------------------------------------ equilibria
    def equilibrium(self, t: float, tol: float = 1e-12) -> np.ndarray:
        """``β*`` with ``β̈(t, β*, 0) = 0`` at a time ``t`` where ``y_d`` is at rest."""
        beta = self.system.q_rest[self.p].copy()
        zero = np.zeros(self.np)
        for _ in range(30):
            f = self.acceleration(t, beta, zero)
            if np.max(np.abs(f)) < tol:
                return beta
            Jf = np.empty((self.np, self.np))
            for j in range(self.np):
                e = np.zeros(self.np)
                e[j] = 1e-6
                Jf[:, j] = (
                    self.acceleration(t, beta + e, zero) - self.acceleration(t, beta - e, zero)
                ) / 2e-6
            beta = beta - np.linalg.solve(Jf, f)
        raise FFPlannerError(
            f"stable inversion: no equilibrium of the internal dynamics found at t = {t:.4f} s"
        )

    def linearization(self, t: float, beta: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """``∂ż/∂z`` at ``(β, 0)`` by central differences, shape (2 n_p, 2 n_p)."""
        z0 = np.concatenate([beta, np.zeros(self.np)])
        n = 2 * self.np
        out = np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = step
            out[:, j] = (self.rhs(t, z0 + e) - self.rhs(t, z0 - e)) / (2 * step)
        return out


def _projectors(jac: np.ndarray, keep: str) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``W`` with ``W (z − z*) = 0`` ⇔ ``z − z*`` in the ``keep`` (``"unstable"`` or
    ``"stable"``) invariant subspace; also returns the eigenvalues."""
    lam, left = np.linalg.eig(jac.T)
    if np.any(np.abs(lam.real) < 1e-9 * max(1.0, np.abs(lam).max())):
        raise FFPlannerError(
            "stable inversion: the linearized internal dynamics has an "
            f"eigenvalue on the imaginary axis ({lam}); the equilibrium "
            "must be hyperbolic"
        )
    rows = []
    drop = lam.real < 0 if keep == "unstable" else lam.real > 0
    for i in np.flatnonzero(drop):
        if lam[i].imag < -1e-12:
            continue  # its conjugate gives the same two real rows
        w = left[:, i]
        rows.append(w.real)
        if abs(lam[i].imag) > 1e-12:
            rows.append(w.imag)
    W = np.array(rows).reshape(len(rows), jac.shape[0])
    return W, lam


@dataclass
class StableInversion:
    """The stable-inversion solution sampled at ``t`` (N,) [s]: ``beta``, ``beta_dot``
    (N, n_p), ``q`` (N, nq), ``v``, ``qdd`` (N, nv), ``u`` (N, nu); the equilibria
    ``beta_start``, ``beta_end``, the eigenvalues of the linearized internal dynamics
    there, the BVP status and the objective ``J = Σ_{k<N} h Σ β_k²``."""

    t: np.ndarray
    beta: np.ndarray
    beta_dot: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    objective: float
    beta_start: np.ndarray
    beta_end: np.ndarray
    eigenvalues_start: np.ndarray
    eigenvalues_end: np.ndarray
    bvp_status: int
    bvp_message: str
    bvp_nodes: int
    solve_time_s: float
    info: dict[str, Any] = field(default_factory=dict)
    _sol: Any = field(default=None, repr=False)
    _dyn: Any = field(default=None, repr=False)

    def at(self, times: np.ndarray) -> StableInversion:
        """The same BVP solution sampled at other ``times`` [s] (no new solve)."""
        return _sample(
            self._sol,
            self._dyn,
            np.asarray(times, dtype=float),
            dict(
                objective=0.0,
                beta_start=self.beta_start,
                beta_end=self.beta_end,
                eigenvalues_start=self.eigenvalues_start,
                eigenvalues_end=self.eigenvalues_end,
                bvp_status=self.bvp_status,
                bvp_message=self.bvp_message,
                bvp_nodes=self.bvp_nodes,
                solve_time_s=self.solve_time_s,
                info=dict(self.info),
            ),
        )


def _sample(sol, dyn: InternalDynamics, times: np.ndarray, rest: dict) -> StableInversion:
    npas = dyn.np
    Z = sol.sol(times)
    beta, dbeta = Z[:npas].T, Z[npas:].T
    system = dyn.system
    Q = np.empty((len(times), system.nq))
    V = np.empty((len(times), system.nv))
    QDD = np.empty((len(times), system.nv))
    U = np.empty((len(times), system.nu))
    for k, tk in enumerate(times):
        Q[k], V[k], QDD[k], U[k] = dyn.full_state(float(tk), beta[k], dbeta[k])
    h = np.diff(times)
    rest["objective"] = float(np.sum(h[:, None] * beta[:-1] ** 2))
    return StableInversion(
        t=times, beta=beta, beta_dot=dbeta, q=Q, v=V, qdd=QDD, u=U, **rest, _sol=sol, _dyn=dyn
    )


def solve(
    problem, times: np.ndarray | None = None, mesh: int = 201, tol: float = 1e-5, max_nodes: int = 20000
) -> StableInversion:
    """Solve the stable-inversion BVP for ``problem`` on its horizon ``[0, T]``.

    Args:
        problem: the :class:`~ffplanner.problem.task.Problem` (its ``reference`` and ``seed``).
        times: where to sample the solution (default: the problem's grid of N nodes).
        mesh: initial BVP mesh points; tol: ``solve_bvp`` residual tolerance.

    Raises:
        FFPlannerError: unsupported system, no hyperbolic equilibrium, or the BVP
            solver does not converge.
    """
    t0 = time.perf_counter()
    dyn = InternalDynamics(problem)
    T, npas = dyn.T, dyn.np
    b0, b1 = dyn.equilibrium(0.0), dyn.equilibrium(T)
    W0, lam0 = _projectors(dyn.linearization(0.0, b0), keep="unstable")
    W1, lam1 = _projectors(dyn.linearization(T, b1), keep="stable")
    if W0.shape[0] + W1.shape[0] != 2 * npas:
        raise FFPlannerError(
            f"stable inversion: {W0.shape[0]} + {W1.shape[0]} boundary conditions for {2 * npas} states"
        )
    z0 = np.concatenate([b0, np.zeros(npas)])
    z1 = np.concatenate([b1, np.zeros(npas)])
    _log.info("stable inversion: eigenvalues at start %s, at end %s", lam0, lam1)

    def fun(x, y):
        return dyn.rhs_many(x, y)

    def bc(ya, yb):
        return np.concatenate([W0 @ (ya - z0), W1 @ (yb - z1)])

    x = np.linspace(0.0, T, mesh)
    y = np.zeros((2 * npas, mesh))
    y[:npas] = np.linspace(b0, b1, mesh).T
    sol = solve_bvp(fun, bc, x, y, tol=tol, max_nodes=max_nodes)
    if sol.status != 0:
        raise FFPlannerError(f"stable inversion: solve_bvp did not converge ({sol.message})")
    if times is None:
        times = problem.reference.horizon.times
    return _sample(
        sol,
        dyn,
        np.asarray(times, dtype=float),
        dict(
            objective=0.0,
            beta_start=b0,
            beta_end=b1,
            eigenvalues_start=lam0,
            eigenvalues_end=lam1,
            bvp_status=int(sol.status),
            bvp_message=str(sol.message),
            bvp_nodes=int(sol.x.size),
            solve_time_s=time.perf_counter() - t0,
            info={"max_rms_residual": float(np.max(sol.rms_residuals)), "tol": tol},
        ),
    )


def rel_l2(a: np.ndarray, ref: np.ndarray) -> float:
    """``‖a − ref‖₂ / ‖ref‖₂`` over all samples."""
    return float(np.linalg.norm(np.asarray(a) - ref) / np.linalg.norm(ref))


def compare(result, si: StableInversion) -> dict[str, Any]:
    """Relative L2 differences of the planner ``result`` against stable inversion ``si``
    (same time grid): ``beta``, each control by actuator name, and ``objective``."""
    if len(result.t) != len(si.t) or not np.allclose(result.t, si.t):
        raise FFPlannerError(
            "compare: the planner result and the stable inversion are not sampled on the same grid"
        )
    out: dict[str, Any] = {"beta": rel_l2(result.beta, si.beta), "u": {}}
    for i, name in enumerate(result.actuator_names):
        out["u"][name] = rel_l2(result.u[:, i], si.u[:, i])
    out["objective"] = abs(result.objective - si.objective) / abs(si.objective)
    out["objective_planner"] = float(result.objective)
    out["objective_stable_inversion"] = si.objective
    return out
