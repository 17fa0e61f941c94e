"""Linearization of the forward dynamics about a plan, its discretization, and TV-LQR.

The forward dynamics of the replay (:func:`ffplanner.model.dynamics.forward_dynamics`),

    q̇ = v,   v̇ = ABA(q, v, τ),   τ = A u − K (q − q_rest) − D v,

is linearized about the planned nodes ``(q_k, v_k, u_k)`` in the deviation state

    x = (δq, δv),   q = q_plan ⊕ δq,   v = v_plan + δv      (2 nv,),

with ``δq`` in the tangent space at the planned configuration (Pinocchio's
``integrate``/``difference``; on Euclidean coordinates simply ``q − q_plan``). Then
``ẋ ≈ A_k x + B_k (u − u_k)`` with

    A_k = [[L_k, I], [∂v̇/∂q, ∂v̇/∂v]],   B_k = [[0], [M⁻¹ A]],

where ``∂v̇/∂q = ABA_q − M⁻¹ K ∂(q ⊖ q_rest)/∂q`` and ``∂v̇/∂v = ABA_v − M⁻¹ D`` come
from Pinocchio's analytic ``computeABADerivatives`` plus the passive joints' springs
and dampers, which Pinocchio does not model. ``L_k = ∂(d/dt (q ⊖ q_plan))/∂δq`` is
zero on Euclidean and one-dimensional joints (revolute, prismatic, continuous) and
``−ad(v_plan)`` on the multi-dimensional Lie groups (free flyer, planar base); it is
obtained from central differences of Pinocchio's analytic ``dDifference``.

The linearization is for open chains: a system with loop closures has a constrained
(DAE) dynamics, which this module refuses with :class:`ClosedChainError`. Runs of
the absolute-coordinate formulation are handled as the replay handles them, on the
minimal tree (:func:`ffplanner.analysis.replay.minimal_view`).

Discretization (:func:`discretize`) is per interval ``[t_k, t_{k+1}]`` with its own
step ``h_k`` (non-uniform grids): the exponential of the augmented matrix of the
interval's mean ``(A_k + A_{k+1})/2``, ``(B_k + B_{k+1})/2`` (second order in ``h_k``,
the first Magnus term by the trapezoidal rule), with the control held constant
(``Γ``) or, in :func:`discretize_linear_hold`, linear between the nodes as the replay
applies it. :func:`tvlqr` solves the discrete-time time-varying LQR by the backward
Riccati recursion; :func:`default_weights` picks its weights from the plan's scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ffplanner import native
from ffplanner.analysis.expm import expm
from ffplanner.errors import ConfigError
from ffplanner.model.system import System

#: an open loop counts as unstable when it amplifies a deviation by more than this
#: factor over the horizon (see :func:`is_unstable`)
UNSTABLE_GROWTH = 100.0


class ClosedChainError(ConfigError):
    """The linearization (and the LQR replay built on it) is for open-chain systems."""

    def __init__(self, system: System) -> None:
        super().__init__(
            f"system '{system.name}' has {len(system.closures)} loop closure(s) "
            f"({', '.join(c.name for c in system.closures)}): the linearization and the "
            "LQR replay are for open-chain systems (their state is (q, v) without "
            "constraints)",
            file=system.source,
            field="closures",
            expected="a system without loop closures",
        )


@dataclass(frozen=True)
class Linearization:
    """The continuous-time linearization ``ẋ = A x + B δu`` at the planned nodes.

    Attributes:
        t: node times (N,) [s], strictly increasing (steps may vary).
        A: (N, 2 nv, 2 nv) [1/s and 1/s²]: rows ``(δq̇, δv̇)``, columns ``(δq, δv)``.
        B: (N, 2 nv, nu) [1/kg, rad/(N m s²), ...]: ``∂(δq̇, δv̇)/∂u``.
    """

    t: np.ndarray
    A: np.ndarray
    B: np.ndarray

    @property
    def nx(self) -> int:
        return int(self.A.shape[1])

    @property
    def steps(self) -> np.ndarray:
        """Interval lengths ``h_k = t_{k+1} − t_k`` (N − 1,) [s]."""
        return np.diff(self.t)


def _check_plan(system: System, q, v, u, t) -> tuple[np.ndarray, ...]:
    q, v, u, t = (np.asarray(a, dtype=float) for a in (q, v, u, t))
    n = t.shape[0] if t.ndim == 1 else -1
    for name, arr, width in (("q", q, system.nq), ("v", v, system.nv), ("u", u, system.nu)):
        if arr.ndim != 2 or arr.shape != (n, width):
            raise ConfigError(
                f"got shape {arr.shape}", field=name, expected=f"({n}, {width}): one row per node of t"
            )
    if n < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigError(
            "the node times are not strictly increasing (or fewer than 2)",
            field="t",
            expected="at least 2 strictly increasing times [s]",
        )
    for name, arr in (("q", q), ("v", v), ("u", u)):
        if not np.all(np.isfinite(arr)):
            raise ConfigError("contains NaN or infinity", field=name, expected="finite values")
    return q, v, u, t


def _group_term(system: System, q: np.ndarray, v: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """``L = ∂/∂δ [d/dt (q ⊖ q_p)]`` at ``q = q_p``, ``v = v_p`` (nv, nv).

    With ``δ = difference(q_p, q)``, ``δ̇ = D₀(q_p, q) v_p + D₁(q_p, q) v`` (Pinocchio's
    ``dDifference`` with respect to its two arguments); ``L`` is its derivative along
    ``q = q_p ⊕ δ`` at ``δ = 0``, block diagonal over the joints and zero on joints with
    commutative groups (one velocity coordinate), where it is not computed.
    """
    model = system.model
    L = np.zeros((system.nv, system.nv))
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.nv < 2 or jm.nq == jm.nv:
            continue
        for i in range(jm.idx_v, jm.idx_v + jm.nv):
            cols = []
            for sgn in (1.0, -1.0):
                e = np.zeros(system.nv)
                e[i] = sgn * step
                qe = pin.integrate(model, q, e)
                cols.append(
                    pin.dDifference(model, q, qe, pin.ARG0) @ v + pin.dDifference(model, q, qe, pin.ARG1) @ v
                )
            col = (cols[0] - cols[1]) / (2 * step)
            sl = slice(jm.idx_v, jm.idx_v + jm.nv)
            L[sl, i] = col[sl]
    return L


def acceleration_derivatives(
    system: System, data: pin.Data, q: np.ndarray, v: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic ``(∂v̇/∂q, ∂v̇/∂v, ∂v̇/∂u)`` of the forward dynamics at one state, shapes
    (nv, nv), (nv, nv), (nv, nu); ``∂/∂q`` in tangent coordinates (``q ⊕ δq``).

    ``data`` is a ``system.model.createData()`` of the caller.
    """
    dq, dv, du = _acceleration_derivatives(system, data, q[None], v[None], u[None])
    return dq[0], dv[0], du[0]


def _acceleration_derivatives(
    system: System, data: pin.Data, Q: np.ndarray, V: np.ndarray, U: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`acceleration_derivatives` at every row of ``Q`` (N, nq), ``V`` (N, nv) and
    ``U`` (N, nu): Pinocchio's ABA derivatives of all rows in one compiled call where the
    extension is built, the spring, damper and input terms vectorized over the rows."""
    euclid = system.is_euclidean
    disp = Q - system.q_rest if euclid else np.array([system.elastic_displacement(q) for q in Q])
    tau = U @ system.A.T - system.K * disp - system.D * V
    if native.available():
        dq, dv, minv = native.aba_derivatives(system.model, data, Q, V, tau)
    else:
        rows = [
            [a.copy() for a in pin.computeABADerivatives(system.model, data, q, v, tk)]
            for q, v, tk in zip(Q, V, tau, strict=True)
        ]
        dq, dv, minv = (np.array(a) for a in zip(*rows, strict=True))
    # τ depends on (q, v) through the springs and dampers: chain rule through M⁻¹
    if euclid:
        dq -= minv * system.K[None, None, :]
    elif np.any(system.K):
        model, rest = system.model, system.q_rest
        dd = np.array([pin.dDifference(model, rest, q, pin.ARG1) for q in Q])
        dq -= minv @ (system.K[None, :, None] * dd)
    dv -= minv * system.D[None, None, :]
    return dq, dv, minv @ system.A


def linearize(system: System, q: np.ndarray, v: np.ndarray, u: np.ndarray, t: np.ndarray) -> Linearization:
    """Linearize the forward dynamics at every node of a plan.

    Args:
        system: the open-chain system (no loop closures).
        q: (N, nq) configurations; v: (N, nv) velocities; u: (N, nu) controls [N, N m];
        t: (N,) node times [s], strictly increasing.

    Raises:
        ClosedChainError: the system has loop closures.
        ConfigError: arrays of the wrong shape, non-finite values, times not increasing.
    """
    if system.nlam:
        raise ClosedChainError(system)
    q, v, u, t = _check_plan(system, q, v, u, t)
    nv, nu = system.nv, system.nu
    n = len(t)
    A = np.zeros((n, 2 * nv, 2 * nv))
    B = np.zeros((n, 2 * nv, nu))
    A[:, :nv, nv:] = np.eye(nv)
    A[:, nv:, :nv], A[:, nv:, nv:], B[:, nv:] = _acceleration_derivatives(
        system, system.model.createData(), q, v, u
    )
    if not system.is_euclidean:
        for k in range(n):
            A[k, :nv, :nv] = _group_term(system, q[k], v[k])
    return Linearization(t=t.copy(), A=A, B=B)


def mode_rates(lin: Linearization, floor: np.ndarray) -> np.ndarray:
    """The spectral radius of ``A`` on each interval, the larger of its two nodes'
    [1/s], shape (N − 1,), where it is at least ``floor`` (N − 1,) [1/s]; elsewhere a
    value below ``floor`` (the bound ``‖A‖∞ >= |λ|``: the eigenvalues are computed
    only at nodes whose bound reaches the floor of an adjacent interval)."""
    node = np.abs(lin.A).sum(axis=2).max(axis=1)  # (N,)
    floor = np.asarray(floor, dtype=float)
    need = np.zeros(len(node), dtype=bool)
    need[:-1] |= node[:-1] >= floor
    need[1:] |= node[1:] >= floor
    need &= np.isfinite(node)  # a non-finite A (an overflowed plan) keeps its inf bound
    if need.any():
        node[need] = np.abs(np.linalg.eigvals(lin.A[need])).max(axis=1)
    return np.maximum(node[:-1], node[1:])


def state_deviation(
    system: System, q: np.ndarray, v: np.ndarray, q_plan: np.ndarray, v_plan: np.ndarray
) -> np.ndarray:
    """The deviation state ``x = (q ⊖ q_plan, v − v_plan)`` (2 nv,) [rad or m, and per s]."""
    dq = q - q_plan if system.is_euclidean else pin.difference(system.model, q_plan, q)
    return np.concatenate([dq, v - v_plan])


# ------------------------------------------------------------------ discretization
def _interval_means(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    return 0.5 * (lin.A[:-1] + lin.A[1:]), 0.5 * (lin.B[:-1] + lin.B[1:])


def discretize(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """Per-interval transition matrices with the control held constant (zero-order hold).

    For each interval ``k`` with its own step ``h_k``: ``x_{k+1} ≈ Φ_k x_k + Γ_k δu_k``,
    ``[Φ_k Γ_k; 0 I] = expm(h_k [Ā_k B̄_k; 0 0])`` with ``Ā_k, B̄_k`` the means of the
    linearizations at the interval's two nodes.

    Returns:
        ``Φ`` (N − 1, 2 nv, 2 nv) [-] and ``Γ`` (N − 1, 2 nv, nu).
    """
    Am, Bm = _interval_means(lin)
    nx, nu = lin.nx, lin.B.shape[2]
    h = lin.steps[:, None, None]
    aug = np.zeros((len(Am), nx + nu, nx + nu))
    aug[:, :nx, :nx] = h * Am
    aug[:, :nx, nx:] = h * Bm
    e = expm(aug)  # one batched call: a Python loop over the intervals costs far more
    return e[:, :nx, :nx].copy(), e[:, :nx, nx:].copy()


def discretize_linear_hold(lin: Linearization) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-interval transition with the control linear between the nodes (as the replay
    applies it): ``x_{k+1} ≈ Φ_k x_k + Γ⁰_k δu_k + Γ¹_k δu_{k+1}``.

    Returns:
        ``Φ`` (N − 1, 2 nv, 2 nv), ``Γ⁰`` and ``Γ¹`` (N − 1, 2 nv, nu), from the exponential
        of ``h_k [Ā B̄ 0; 0 0 I/h_k; 0 0 0]`` (the interval's mean linearization).
    """
    Am, Bm = _interval_means(lin)
    nx, nu = lin.nx, lin.B.shape[2]
    h = lin.steps[:, None, None]
    aug = np.zeros((len(Am), nx + 2 * nu, nx + 2 * nu))
    aug[:, :nx, :nx] = h * Am
    aug[:, :nx, nx : nx + nu] = h * Bm
    aug[:, nx : nx + nu, nx + nu :] = np.eye(nu)
    e = expm(aug)
    # u(s) = δu_k + (s/h)(δu_{k+1} − δu_k): e[:nx, nx:nx+nu] integrates the constant
    # part, e[:nx, nx+nu:] the ramp
    ga, gb = e[:, :nx, nx : nx + nu], e[:, :nx, nx + nu :]
    return e[:, :nx, :nx].copy(), ga - gb, gb.copy()


# ------------------------------------------------------------------ LQR
def step_stiffness(lin: Linearization, feedback: np.ndarray | None = None) -> np.ndarray:
    """Per interval, ``h_k`` times the spectral radius of the (closed-loop) state matrix
    ``A_k − B_k G_k`` at its start (N − 1,) [-]: how far outside an explicit integrator's
    stability region one step over the interval would be (DOP853's reaches about 6).

    Args:
        lin: the linearization.
        feedback: gains ``G`` (N, nu, 2 nv) or (nu, 2 nv) of a feedback ``u = u_ff − G x``
            [N/m, N s/m, ...]; ``None``: the open loop.
    """
    A = lin.A[:-1]
    if feedback is not None:
        G = np.broadcast_to(np.asarray(feedback, dtype=float), (len(lin.t),) + np.shape(feedback)[-2:])
        A = A - lin.B[:-1] @ G[:-1]
    radius = np.abs(np.linalg.eigvals(A)).max(axis=1)
    return lin.steps * radius


def open_loop_growth(lin: Linearization) -> tuple[float, float]:
    """The fastest growth of the frozen-time linearizations: the largest real part of
    the eigenvalues of ``A_k`` over the nodes [1/s], and its node time [s].

    On a moving machine this is only indicative (velocity-dependent terms give frozen
    eigenvalues that the time variation undoes); :func:`transition_growth` measures
    what the flow does.
    """
    rates = np.linalg.eigvals(lin.A).real.max(axis=1)
    k = int(np.argmax(rates))
    return float(rates[k]), float(lin.t[k])


def transition_growth(lin: Linearization) -> tuple[float, float]:
    """How much the linearized open loop amplifies a deviation from the start: the
    largest spectral radius of the transition matrices ``Φ(t_k, t_0) = Φ_{k−1} ⋯ Φ_0``
    over the nodes, and the node time [s] where it is reached.

    The spectral radius does not depend on the units of the state (it is invariant under
    scaling), and it stays 1 on the double integrators of unsprung actuated joints and
    on undamped oscillators, whose transition matrices grow only polynomially or not
    at all; an exponential instability ``e^{λ t}`` shows as the factor ``e^{λ (t − t_0)}``.

    Returns:
        ``(factor [-], t [s])``; the mean rate is ``log(factor) / (t − t_0)`` [1/s].
    """
    return product_growth(discretize(lin)[0], lin.t)


#: products whose spectral radii are computed in one batched call (bounds its workspace)
_CHUNK = 256


def product_growth(phi: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    """:func:`transition_growth` of given per-interval transition matrices ``phi``
    (N-1, nx, nx) on the node times ``t`` [s]: ``(factor [-], t [s])``."""
    if not len(phi):
        return 1.0, float(t[0])
    products = native.transition_products if native.available() else _transition_products
    P, log_scale, bad = products(phi)
    if bad >= 0:
        raise ConfigError(
            f"the transition matrix is not finite at t = {t[bad + 1]:.4f} s",
            field="Phi",
            expected="a finite linearization",
        )
    log_rho = np.empty(len(P))
    for k in range(0, len(P), _CHUNK):
        # the spectral radii of a chunk of products in one batched call
        radius = np.abs(np.linalg.eigvals(P[k : k + _CHUNK])).max(axis=1)
        log_rho[k : k + _CHUNK] = log_scale[k : k + _CHUNK] + np.log(np.maximum(radius, 1e-300))
    if log_rho.max() <= 0.0:
        return 1.0, float(t[0])
    k = int(np.argmax(log_rho))
    return float(np.exp(min(float(log_rho[k]), 700.0))), float(t[k + 1])


def _transition_products(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`ffplanner.native.transition_products` in numpy: the running products
    ``Φ_k ⋯ Φ_0``, each normalized, with the logs of the norms summed aside (so that a
    fast instability over a long horizon does not overflow), and ``-1`` or the first
    ``k`` whose product is not finite."""
    P = np.eye(phi.shape[1])
    out = np.empty_like(phi)
    log_scale = np.empty(len(phi))
    total = 0.0
    for k, f in enumerate(phi):
        P = f @ P
        norm = float(np.linalg.norm(P))
        if not (np.isfinite(norm) and norm > 0):
            return out, log_scale, k
        P /= norm
        total += np.log(norm)
        out[k], log_scale[k] = P, total
    return out, log_scale, -1


def closed_loop_growth(closed: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    """:func:`transition_growth` of given discrete transition matrices ``closed``
    (N − 1, nx, nx), e.g. the LQR closed loop of :func:`tracking_gains`, on nodes ``t``."""
    return product_growth(np.asarray(closed, dtype=float), np.asarray(t, dtype=float))


def is_unstable(factor: float, threshold: float = UNSTABLE_GROWTH) -> bool:
    """Whether a growth factor of :func:`transition_growth` makes an open-loop replay
    measure the instability rather than the feed-forward: more than ``threshold``
    (default 100: two orders of magnitude, ``log(100) ≈ 4.6`` e-folds over the horizon,
    i.e. a mean rate above ``4.6 / T``)."""
    if not threshold > 1:
        raise ConfigError(f"got {threshold!r}", field="threshold", expected="a factor > 1")
    return bool(factor > threshold)


@dataclass(frozen=True)
class OpenLoopReport:
    """The open-loop stability of a plan (:func:`open_loop_report`).

    Attributes:
        unstable: the growth factor exceeds the threshold.
        growth_factor: :func:`transition_growth`'s factor [-], reached at ``t_s`` [s].
        rate_per_s: its mean rate ``log(growth_factor) / (t_s − t_0)`` [1/s] (0 if no growth).
        peak_rate_per_s, t_peak_s: :func:`open_loop_growth` (frozen-time eigenvalues).
        threshold: the growth factor above which the open loop counts as unstable.
    """

    unstable: bool
    growth_factor: float
    rate_per_s: float
    t_s: float
    peak_rate_per_s: float
    t_peak_s: float
    threshold: float = UNSTABLE_GROWTH

    def as_dict(self) -> dict[str, float | bool]:
        return {
            "unstable": self.unstable,
            "rate_per_s": self.rate_per_s,
            "t_s": self.t_s,
            "growth_factor": self.growth_factor,
            "threshold": self.threshold,
            "peak_rate_per_s": self.peak_rate_per_s,
            "t_peak_s": self.t_peak_s,
        }


def open_loop_report(lin: Linearization, threshold: float = UNSTABLE_GROWTH) -> OpenLoopReport:
    """Growth factor, mean and peak rates, and the verdict, of a linearized plan."""
    factor, t_f = transition_growth(lin)
    peak, t_peak = open_loop_growth(lin)
    span = t_f - float(lin.t[0])
    rate = float(np.log(factor) / span) if span > 0 and factor > 1 else 0.0
    return OpenLoopReport(
        unstable=is_unstable(factor, threshold),
        growth_factor=factor,
        rate_per_s=rate,
        t_s=t_f,
        peak_rate_per_s=peak,
        t_peak_s=t_peak,
        threshold=threshold,
    )
