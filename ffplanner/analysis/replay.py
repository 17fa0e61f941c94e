"""Independent replay of a planned feed-forward.

The planned controls ``u_k`` are applied to the *forward* dynamics of the machine and
integrated by an adaptive SciPy integrator at tight tolerance, from the planned
initial state ``(q_1, v_1)``. Nothing of the transcription is reused: the
accelerations come from Pinocchio's articulated-body algorithm (ABA) with the
spring-damper forces of the passive joints added by hand,

    qdd = ABA(q, v, tau),   tau = A u(t) - K (q - q_rest) - D v   [N or N m].

Closed loops (systems with loop closures ``Φ(q) = 0``) use the constraint dynamics
instead: the index-1 KKT system with CRBA/RNEA and Baumgarte stabilization, see
:func:`constrained_dynamics`; the planned initial velocity is projected onto
``B v = 0`` (the transcription imposes ``Φ = 0`` only at the nodes), and the replay
reports the closure drift.

Runs of the absolute-coordinate formulation are replayed on the minimal tree (their
joint coordinates come first in ``q``); the dynamics check at the nodes is skipped
for them, since that formulation meets the joint constraints only at position level.

Configurations on Lie groups (continuous joints, free flyers: ``nq ≠ nv``) are
integrated in local coordinates: on each interval ``q = q_k ⊕ δ`` with
``δ̇ = (∂(q_k ⊕ δ)/∂δ)⁻¹ v`` (Pinocchio's ``integrate``/``dIntegrate``).

``u(t)`` is interpolated **piecewise linearly** between the nodes: the
generalized-α transcription enforces the equations of motion at the nodes only, with
``u_k`` paired with ``qdd_k`` at ``t_k``, so the linear interpolant is the
second-order-consistent one (its error, ``O(h²)``, is of the order of the scheme's).
The integration restarts at every node (the interpolant has kinks there), so the
integrator never steps across a kink.

The output deviation ``y(q(t)) - y_d(t)`` is reported per output component and per
named output (Euclidean norm of its components), max and RMS over the samples. At
the nodes ``y_d`` is the planned ``y_des`` exactly; between nodes it needs the
task's :class:`~ffplanner.problem.paths.Reference` (pass ``reference=``).

Optional weak PD feedback on the actuated joints, ``u = u_ff + kp (q_p - q) + kd (v_p -
v)`` on the actuated coordinates, with ``q_p, v_p`` the planned trajectory (cubic
Hermite between nodes), compares feed-forward + feedback with feedback alone.

An unstable open loop (a gravity-loaded arm) makes the feed-forward replay diverge
for physical reasons, whatever the quality of ``u``. Every replay of an open chain
reports how much the linearized open loop amplifies deviations over the horizon
(``stats["open_loop"]``, :func:`ffplanner.analysis.linearization.open_loop_report`), and
``lqr=True`` adds time-varying LQR feedback on the full state, computed from the
plan's own linearization, ``u = u_ff − K(t) (x − x_p)`` with ``x − x_p = (q ⊖ q_p,
v − v_p)``; ``K(t)`` is linear between the nodes like ``u_ff``. The remaining
deviation then measures the feed-forward, not the instability; ``feedforward=False``
gives LQR alone for comparison. The node times may have any (non-uniform) steps.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from ffplanner.analysis import linearization as lz
from ffplanner.analysis.lqr import LQRWeights, tracking_gains
from ffplanner.analysis.replay_files import (
    ReplayTrace,
    check_consistency,
    check_gains,
    deviation_stats,
    gains,
    minimal_view,
    plot_replays,
    system_for_run,
    write_replay,
)
from ffplanner.errors import ConfigError, FFPlannerError
from ffplanner.model.dynamics import constrained_dynamics, forward_dynamics
from ffplanner.model.system import System

if TYPE_CHECKING:  # result imports the accuracy estimate, which uses this module
    from ffplanner.run.result import Result

__all__ = [
    "METHODS",
    "ReplayOptions",
    "ReplayResult",
    "check_consistency",
    "minimal_view",
    "forward_dynamics",
    "constrained_dynamics",
    "replay",
    "system_for_run",
    "write_replay",
    "plot_replays",
]

_log = logging.getLogger(__name__)

METHODS = ("auto", "DOP853", "Radau", "RK45", "LSODA", "BDF")

#: ``method="auto"`` integrates with Radau (implicit) where the step times the spectral
#: radius of the linearized loop, ``h ρ(A − B G)``, exceeds this (DOP853's stability
#: region reaches about 6): PD of kp 100, kd 20 on a light arm's joints makes it 10⁴, and
#: DOP853 then takes 50× as long as Radau
STIFF_STEP = 50.0


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay.

    Attributes:
        method: SciPy ``solve_ivp`` method (``DOP853`` explicit, ``Radau`` implicit), or
            ``auto``: DOP853, unless the feedback makes the closed loop stiff (some
            ``h_k ρ(A_k − B_k G_k) > STIFF_STEP``: the spectral radius of the linearized
            closed loop times the step), then Radau; closed chains (not linearized) DOP853.
        rtol, atol: integrator tolerances (relative, absolute in SI units).
        kp: PD stiffness on the actuated joints [N/m or N m/rad], scalar or one per actuator.
        kd: PD damping on the actuated joints [N s/m or N m s/rad], scalar or per actuator.
        feedforward: apply the planned ``u`` (``False``: feedback alone).
        samples_per_interval: output samples per grid interval (1: the nodes only; more
            needs a reference).
        baumgarte: ω [rad/s] of the Baumgarte stabilization ``B qdd = −Ḃv − 2ω B v − ω² Φ``
            of loop closures (closed-loop systems only).
        lqr: add TV-LQR feedback on the full state from the plan's linearization
            (open chains only; replaces nothing: PD gains, if any, act as well).
        lqr_weights: its weights (default :class:`~ffplanner.analysis.lqr.LQRWeights`).
    """

    method: str = "auto"
    rtol: float = 1e-10
    atol: float = 1e-10
    kp: float | tuple[float, ...] = 0.0
    kd: float | tuple[float, ...] = 0.0
    feedforward: bool = True
    samples_per_interval: int = 1
    baumgarte: float = 20.0
    lqr: bool = False
    lqr_weights: LQRWeights | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"got {self.method!r}", field="method", expected="one of " + ", ".join(METHODS))
        for name in ("rtol", "atol"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and 0 < val < 1):
                raise ConfigError(f"got {val!r}", field=name, expected="a number in (0, 1)")
        check_gains(self.kp, self.kd)
        if not (isinstance(self.baumgarte, (int, float)) and 0 <= self.baumgarte < 1e6):
            raise ConfigError(f"got {self.baumgarte!r}", field="baumgarte", expected="a frequency >= 0 rad/s")
        if (
            isinstance(self.samples_per_interval, bool)
            or int(self.samples_per_interval) != self.samples_per_interval
            or self.samples_per_interval < 1
        ):
            raise ConfigError(
                f"got {self.samples_per_interval!r}", field="samples_per_interval", expected="an integer >= 1"
            )
        if not isinstance(self.lqr, bool):
            raise ConfigError(f"got {self.lqr!r}", field="lqr", expected="true or false")
        if self.lqr_weights is not None and not isinstance(self.lqr_weights, LQRWeights):
            raise ConfigError(
                f"got {self.lqr_weights!r}",
                field="lqr_weights",
                expected="an ffplanner.analysis.lqr.LQRWeights",
            )

    @property
    def has_pd(self) -> bool:
        return bool(np.any(np.asarray(self.kp) > 0) or np.any(np.asarray(self.kd) > 0))

    @property
    def has_feedback(self) -> bool:
        return self.has_pd or self.lqr


@dataclass
class ReplayResult(ReplayTrace):
    """A replay by this module (:class:`~ffplanner.analysis.replay_files.ReplayTrace` plus the
    options it ran with)."""

    options: ReplayOptions = field(default_factory=ReplayOptions)

    def summary(self) -> dict[str, Any]:
        """JSON-able summary (statistics, options, and the per-sample deviations)."""
        o = self.options
        return {
            "options": {
                "method": o.method,
                "rtol": o.rtol,
                "atol": o.atol,
                "kp": np.atleast_1d(o.kp).tolist(),
                "kd": np.atleast_1d(o.kd).tolist(),
                "feedforward": o.feedforward,
                "lqr": o.lqr,
                "samples_per_interval": o.samples_per_interval,
                "interpolation": "piecewise linear u between nodes",
            },
            **self.stats,
            "series": {
                "t": self.t.tolist(),
                "error": {lab: self.error[:, i].tolist() for i, lab in enumerate(self.output_labels)},
            },
        }


def _feedback_gains(system: System, kp: np.ndarray, kd: np.ndarray, lqr_gains) -> np.ndarray:
    """The replay's feedback as ``u = u_ff − G x`` on ``x = (δq, δv)``: PD on the actuated
    coordinates plus the LQR's gains, (N, nu, 2 nv) or (nu, 2 nv)."""
    nv, nu = system.nv, system.nu
    sel = np.zeros((nu, nv))
    sel[np.arange(nu), system.actuated_v] = 1.0
    G = np.hstack([kp[:, None] * sel, kd[:, None] * sel])
    return G if lqr_gains is None else G + lqr_gains


def replay(
    result: Result, system: System, options: ReplayOptions | None = None, reference=None, check: bool = True
) -> ReplayResult:
    """Integrate the forward dynamics under the planned controls of ``result``.

    Args:
        result: a planned run (nodes ``t`` (N,), ``q``, ``v``, ``u`` ...).
        system: the system it was planned for (checked unless ``check=False``).
        options: integrator, gains and sampling.
        reference: the task's reference ``y_d(t)`` (needed when
            ``samples_per_interval > 1``; otherwise ``result.y_des`` is used at the nodes).

    Returns:
        The replay with deviation statistics in ``stats``: ``labels`` (per component)
        and ``outputs`` (per named output: norm of its components), each with ``max``
        and ``rms`` [m, or rad for orientation outputs: ``unit``], ``t_max`` [s];
        ``max_state_deviation_at_nodes`` (replayed vs planned ``q``, ``v``); ``nfev``;
        ``wall_time_s``; for closed loops the closure drift; ``open_loop`` (the
        linearized open loop's growth, :class:`~ffplanner.analysis.linearization.OpenLoopReport`;
        ``unstable: None`` for closed loops); with ``lqr`` the LQR's weights and closed-loop
        growth (``lqr``).

    Raises:
        ConfigError: bad options or a system that does not match the run;
            :class:`~ffplanner.analysis.linearization.ClosedChainError` for ``lqr`` on a closed loop.
        FFPlannerError: the integrator fails (e.g. the state blows up).
    """
    options = options or ReplayOptions()
    result, absolute = minimal_view(result, system)
    if options.samples_per_interval > 1 and reference is None:
        raise ConfigError(
            "sampling between nodes needs the task's reference y_d(t)",
            field="samples_per_interval",
            expected="1, or pass the task",
        )
    if check and not absolute:
        check_consistency(system, result)
    wall0 = time.perf_counter()
    model = system.model
    data = model.createData()
    nv, nu = system.nv, system.nu
    euclid = system.is_euclidean
    closed = system.nlam > 0
    kp = gains(options.kp, nu, "kp")
    kd = gains(options.kd, nu, "kd")
    act = system.actuated_v
    pd = options.has_pd
    tk, Q, V, QDD, U = result.t, result.q, result.v, result.qdd, result.u
    ff = 1.0 if options.feedforward else 0.0
    N = len(tk)
    m = options.samples_per_interval
    stats: dict[str, Any] = {"labels": {}, "outputs": {}}
    lqr_gains = None
    if closed:
        if options.lqr:
            raise lz.ClosedChainError(system)
        stats["open_loop"] = {"unstable": None, "note": "closed loop: not linearized"}
    else:
        lin = lz.linearize(system, Q, V, U, tk)
        stats["open_loop"] = lz.open_loop_report(lin).as_dict()
        if options.lqr:
            lqr_gains, closed_loop = tracking_gains(lin, system, U, options.lqr_weights)
            growth, t_growth = lz.closed_loop_growth(closed_loop, tk)
            w = options.lqr_weights or LQRWeights()
            stats["lqr"] = {
                "position_scale": w.position,
                "velocity_scale": w.velocity,
                "control_floor": w.control_floor,
                "terminal": w.terminal,
                "closed_loop_growth_factor": growth,
                "closed_loop_t_s": t_growth,
                "max_gain": float(np.abs(lqr_gains).max()),
                "interpolation": "piecewise linear K between nodes",
            }
    method = options.method
    if not closed:
        stiff = lz.step_stiffness(lin, _feedback_gains(system, kp, kd, lqr_gains))
        k_stiff = int(np.argmax(stiff))
        if method == "auto":
            method = "Radau" if stiff[k_stiff] > STIFF_STEP else "DOP853"
        stats["integrator"] = {
            "method": method,
            "max_step_stiffness": float(stiff[k_stiff]),
            "t_s": float(tk[k_stiff]),
        }
    else:
        method = "DOP853" if method == "auto" else method
        stats["integrator"] = {"method": method}

    def to_q(qs, d):
        return qs + d if euclid else pin.integrate(model, qs, d)

    def control(k, s, q, v):
        u = ff * (U[k] + s * (U[k + 1] - U[k]))
        if pd or lqr_gains is not None:
            qr, vr = _planned_state(model, euclid, Q, V, QDD, k, s, tk[k + 1] - tk[k])
        if pd:
            dq = (qr - q) if euclid else pin.difference(model, q, qr)
            u = u + kp * dq[act] + kd * (vr[act] - v[act])
        if lqr_gains is not None:
            x = lz.state_deviation(system, q, v, qr, vr)
            u = u - (lqr_gains[k] + s * (lqr_gains[k + 1] - lqr_gains[k])) @ x
        return u

    v_cur = V[0].copy()
    initial_bv = 0.0
    if closed:  # the transcription enforces Φ = 0 at the nodes, not B v = 0: project v_1
        B = system.closure(Q[0])[1]
        initial_bv = float(np.abs(B @ v_cur).max())
        v_cur = v_cur - np.linalg.pinv(B) @ (B @ v_cur)
    q_cur = Q[0].copy()
    ts, qs, vs = [np.array([tk[0]])], [q_cur[None, :]], [v_cur[None, :]]
    nfev = 0
    # per interval, the state is (δ, v) with q = q_start ⊕ δ: Euclidean for any joints
    for k in range(N - 1):
        t0, t1 = float(tk[k]), float(tk[k + 1])
        h = t1 - t0
        q_s = q_cur

        def rhs(t, zz, k=k, t0=t0, h=h, q_s=q_s):
            d, v = zz[:nv], zz[nv:]
            q = to_q(q_s, d)
            u = control(k, (t - t0) / h, q, v)
            if closed:
                qdd = constrained_dynamics(system, data, q, v, u, options.baumgarte)[0]
            else:
                qdd = forward_dynamics(system, data, q, v, u)
            dd = v if euclid else np.linalg.solve(pin.dIntegrate(model, q_s, d, pin.ArgumentPosition.ARG1), v)
            return np.concatenate([dd, qdd])

        t_eval = np.linspace(t0, t1, m + 1)[1:]
        t_eval[-1] = t1
        sol = solve_ivp(
            rhs,
            (t0, t1),
            np.concatenate([np.zeros(nv), v_cur]),
            method=method,
            rtol=options.rtol,
            atol=options.atol,
            t_eval=t_eval,
        )
        nfev += int(sol.nfev)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise FFPlannerError(f"replay: the integrator failed in [{t0:.4f}, {t1:.4f}] s ({sol.message})")
        ts.append(sol.t)
        qs.append(np.array([to_q(q_s, d) for d in sol.y[:nv].T]))
        vs.append(sol.y[nv:].T)
        q_cur, v_cur = qs[-1][-1].copy(), vs[-1][-1].copy()
    t = np.concatenate(ts)
    q, v = np.concatenate(qs), np.concatenate(vs)
    y = np.array([system.output(qq) for qq in q])
    if reference is not None:
        y_des = reference(t)[0]
    else:
        y_des = result.y_des.copy()
    # applied controls at the samples
    uu = np.empty((len(t), nu))
    kk = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, N - 2)
    for i, (ti, k) in enumerate(zip(t, kk, strict=True)):
        uu[i] = control(k, (ti - tk[k]) / (tk[k + 1] - tk[k]), q[i], v[i])
    labels = system.output_labels()
    groups = {
        o.name: list(range(system.output_slice(o.name).start, system.output_slice(o.name).stop))
        for o in system.outputs
    }
    out = ReplayResult(
        t=t, q=q, v=v, u=uu, y=y, y_des=y_des, output_labels=labels, output_groups=groups, options=options
    )
    stats.update(deviation_stats(out, system))
    node_idx = np.arange(0, len(t), m)
    dq_nodes = [
        (a - b) if euclid else pin.difference(model, b, a) for a, b in zip(q[node_idx], Q, strict=True)
    ]
    stats["max_state_deviation_at_nodes"] = {
        "q": float(np.abs(dq_nodes).max()),
        "v": float(np.abs(v[node_idx] - V).max()),
    }
    if closed:
        stats["max_closure_violation"] = float(max(np.abs(system.closure(qq)[0]).max() for qq in q))
        stats["baumgarte_rad_s"] = options.baumgarte
        stats["initial_velocity_closure_residual"] = initial_bv
    if absolute:
        stats["formulation"] = (
            "absolute, replayed in minimal coordinates (the run's joint coordinates q[:, :nq])"
        )
    stats["nfev"] = nfev
    stats["wall_time_s"] = time.perf_counter() - wall0
    stats["nodes"] = N
    out.stats = stats
    _log.info("replay: %s", ", ".join(f"{n} max {s['max']:.3e} m" for n, s in stats["outputs"].items()))
    return out


def _planned_state(model, euclid, Q, V, QDD, k, s, h):
    """Planned ``(q, v)`` inside interval ``k`` at fraction ``s`` (cubic Hermite; on a
    Lie group in the tangent space at ``q_k``)."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    if euclid:
        q = h00 * Q[k] + h10 * h * V[k] + h01 * Q[k + 1] + h11 * h * V[k + 1]
    else:
        d = h10 * h * V[k] + h01 * pin.difference(model, Q[k], Q[k + 1]) + h11 * h * V[k + 1]
        q = pin.integrate(model, Q[k], d)
    v = h00 * V[k] + h10 * h * QDD[k] + h01 * V[k + 1] + h11 * h * QDD[k + 1]
    return q, v
