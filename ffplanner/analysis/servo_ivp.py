"""The classical servo-constraint method (Blajer & Kołodziejczyk; Seifried): Eqs. (1)–(3)
integrated forward as an initial-value problem.

At every step the generalized-α formulae, the dynamics and the servo constraints at
``t_{k+1}`` are solved together for ``(q, v, qdd, a, u)_{k+1}`` by Newton's method.
For a minimum-phase system this is a valid inverse; for a non-minimum-phase one the
internal dynamics is unstable and the integration diverges — the evidence that the
bounded inverse is non-causal and needs the optimal-control approach.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ffplanner.problem.paths import Reference
from ffplanner.transcription.scheme import GeneralizedAlpha

_log = logging.getLogger(__name__)


@dataclass
class ServoIVPResult:
    """Forward servo-constraint integration.

    Attributes:
        t (K,), q (K, nq), v (K, nv), u (K, nu): the steps reached [s, rad/m, N/N m].
        diverged: whether a bound was exceeded or Newton failed before the horizon ended.
        reason: what ended the integration early ("" when it reached the end).
        time: the time [s] where it ended.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    diverged: bool
    reason: str
    time: float


def integrate_servo(
    system,
    reference: Reference,
    q0: np.ndarray,
    scheme: GeneralizedAlpha | None = None,
    max_passive: float = np.pi / 2,
    max_control: float = 1e4,
    newton_iterations: int = 25,
    tol: float = 1e-10,
) -> ServoIVPResult:
    """Integrate the servo-constrained equations forward from rest at ``q0``.

    Args:
        system: the :class:`ffplanner.System` (outputs = the servo constraints).
        reference: desired outputs over the horizon (its grid gives the steps).
        q0: initial configuration consistent with ``y(q0) = y_d(0)`` (nq,).
        scheme: generalized-α parameters (default ρ∞ = 0.5).
        max_passive: bound on |passive coordinates| [rad or m] counted as divergence.
        max_control: bound on |u| [N or N m] counted as divergence.

    Returns:
        ServoIVPResult; ``diverged`` is True when a bound is exceeded or Newton fails.
    """
    s = scheme or GeneralizedAlpha(0.5)
    hz = reference.horizon
    t = hz.times
    h = hz.step
    yd = reference(t)[0]
    nv, nu, m = system.nv, system.nu, system.nlam
    q, v = np.asarray(q0, dtype=float).copy(), np.zeros(nv)
    # consistent start at rest: qdd, u (and λ) from the dynamics and the acceleration-level
    # servo (and closure) constraints
    qdd, u, lam = _initial_acceleration(system, q, v, reference, t[0])
    a = qdd.copy()
    Q, V, U = [q.copy()], [v.copy()], [u.copy()]
    # watched for divergence: the elastic passive joints (displacement from rest), or, if
    # there are none, all passive joints (displacement from the start)
    elastic = [i for p, i in zip(system.passive, system.passive_v, strict=True) if p.stiffness > 0]
    watch = np.array(elastic or list(system.passive_v), dtype=int)
    q_start = q.copy()
    for k in range(len(t) - 1):
        # predictor: unknowns z = (dq (nv), qdd (nv), u (nu)); v and a follow linearly
        qdd_n, u_n, lam_n = qdd.copy(), u.copy(), lam.copy()
        a_n = (s.alpha_f * qdd + (1 - s.alpha_f) * qdd_n - s.alpha_m * a) / (1 - s.alpha_m)
        ok = False
        for _ in range(newton_iterations):
            a_n = (s.alpha_f * qdd + (1 - s.alpha_f) * qdd_n - s.alpha_m * a) / (1 - s.alpha_m)
            v_n = v + h * ((1 - s.gamma) * a + s.gamma * a_n)
            dq = h * v + h * h * ((0.5 - s.beta) * a + s.beta * a_n)
            q_n = pin.integrate(system.model, q, dq)
            r_dyn = system.dynamics(q_n, v_n, qdd_n, u_n)
            y, Jy = system.output_and_jacobian(q_n)
            if m:
                phi, B = system.closure(q_n)
                r_dyn = r_dyn + B.T @ lam_n
                r = np.concatenate([r_dyn, y - yd[k + 1], phi])
            else:
                r = np.concatenate([r_dyn, y - yd[k + 1]])
            if np.max(np.abs(r)) < tol * (1 + np.max(np.abs(u_n))):
                ok = True
                break
            dr_dq, dr_dv, M = system.dynamics_derivatives(q_n, v_n, qdd_n)
            if m:
                dr_dq = dr_dq + system.closure_force_derivative(q_n, lam_n)
            # chain rule through a_n(qdd_n): da/dqdd = (1-af)/(1-am)
            c = (1 - s.alpha_f) / (1 - s.alpha_m)
            dq_dqdd = h * h * s.beta * c * np.eye(nv)  # tangent step (Jacobian of integrate ≈ I·)
            dv_dqdd = h * s.gamma * c * np.eye(nv)
            Jint = pin.dIntegrate(system.model, q, dq, pin.ARG1) if not system.is_euclidean else np.eye(nv)
            ny = system.ny
            J = np.zeros((nv + ny + m, nv + nu + m))
            J[:nv, :nv] = dr_dq @ Jint @ dq_dqdd + dr_dv @ dv_dqdd + M
            J[:nv, nv : nv + nu] = -system.A
            J[nv : nv + ny, :nv] = Jy @ Jint @ dq_dqdd
            if m:
                J[:nv, nv + nu :] = B.T
                J[nv + ny :, :nv] = B @ Jint @ dq_dqdd
            try:
                step = np.linalg.lstsq(J, -r, rcond=None)[0]
            except np.linalg.LinAlgError:
                break
            qdd_n = qdd_n + step[:nv]
            u_n = u_n + step[nv : nv + nu]
            lam_n = lam_n + step[nv + nu :]
            if not np.all(np.isfinite(step)):
                break
        q, v, qdd, a, u, lam = q_n, v_n, qdd_n, a_n, u_n, lam_n
        Q.append(q.copy())
        V.append(v.copy())
        U.append(u.copy())
        passive = np.abs(system.elastic_displacement(q)[watch]) if elastic else np.abs((q - q_start)[watch])
        reason = ""
        if not ok:
            reason = "Newton did not converge"
        elif passive.size and passive.max() > max_passive:
            reason = f"|passive coordinate| {passive.max():.3g} > {max_passive:.3g}"
        elif np.max(np.abs(u)) > max_control:
            reason = f"|u| {np.max(np.abs(u)):.3g} > {max_control:.3g}"
        if reason:
            _log.info("servo-constraint integration diverged at t = %.4f s: %s", t[k + 1], reason)
            return ServoIVPResult(
                t[: k + 2].copy(), np.array(Q), np.array(V), np.array(U), True, reason, float(t[k + 1])
            )
    return ServoIVPResult(t.copy(), np.array(Q), np.array(V), np.array(U), False, "", float(t[-1]))


def _initial_acceleration(system, q, v, reference, t0):
    """``(qdd, u, λ)`` from ``M qdd + h + K e + D v + Bᵀλ = A u``, ``J qdd = ÿ_d − J̇ v`` and
    ``B qdd = −Ḃ v``."""
    _, _, ydd = reference(np.array([t0]))
    _, J = system.output_and_jacobian(q)
    drift = system.frame_velocity_drift(q, v)
    _, _, M = system.dynamics_derivatives(q, v, np.zeros(system.nv))
    rhs_dyn = -system.dynamics(q, v, np.zeros(system.nv), np.zeros(system.nu))
    nv, nu, m = system.nv, system.nu, system.nlam
    if m:
        from ffplanner.model.closures import velocity_drift

        B = system.closure(q)[1]
        ny = J.shape[0]
        K = np.block([[M, -system.A, B.T], [J, np.zeros((ny, nu + m))], [B, np.zeros((m, nu + m))]])
        rhs = np.concatenate([rhs_dyn, ydd[0] - drift, -velocity_drift(system, q, v)])
    else:
        K = np.block([[M, -system.A], [J, np.zeros((J.shape[0], nu))]])
        rhs = np.concatenate([rhs_dyn, ydd[0] - drift])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return sol[:nv], sol[nv : nv + nu], sol[nv + nu :]
