"""Per-interval defects of a plan: the model's true dynamics started from the planned
state at ``t_k``, driven by the planned controls (linear between the nodes, as the replay
applies them), against the planned state at ``t_{k+1}``.

Each interval is integrated by RK4 with ``m`` sub-steps, ``m`` doubled until two
successive answers agree to ``SUBSTEP_RTOL`` of the defect. The intervals are
independent, so all of them advance in lockstep: one RK4 stage evaluates the dynamics at
every interval still being refined, with the joint torques (controls, springs, dampers)
formed for all of them at once and only Pinocchio's ABA called per state. On Lie groups
the state is ``q = q_k ⊕ δ`` in local coordinates; free-flyer and planar joints add the
inverse of the exponential map's Jacobian, ``δ̇ = (∂(q_k ⊕ δ)/∂δ)⁻¹ v``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner import native
from ffplanner.model.dynamics import constrained_dynamics
from ffplanner.model.system import System

#: sub-steps are doubled until two successive answers agree to this fraction of the
#: defect (the integration error must not pollute the estimate), up to MAX_SUBSTEPS
SUBSTEP_RTOL = 1e-2
MAX_SUBSTEPS = 256
#: RK4's amplification ``|R(z)|`` is at least 5 wherever ``|z| >= 4``: an interval whose
#: fastest mode has ``h |λ| >= UNRESOLVED_STEP * MAX_SUBSTEPS`` grows by at least 5^256
#: (1e179) along it at the finest sub-step, so its defect is unbounded without integrating
#: (on the 32-segment flexible link at 100 nodes, h |λ| / 256 = 650 on every interval)
UNRESOLVED_STEP = 4.0


class _Batch:
    """The dynamics ``(δ̇, v̇)`` of the intervals ``idx`` at the fraction ``s`` of their
    steps, for tangent displacements ``d`` and velocities ``v`` (both (len(idx), nv))."""

    def __init__(self, system: System, q0: np.ndarray, u0: np.ndarray, u1: np.ndarray) -> None:
        self.system = system
        self.model = system.model
        self.data = system.model.createData()
        self.q0, self.u0, self.du = q0, u0, u1 - u0
        self.euclid = system.is_euclidean
        self.closed = system.nlam > 0
        # free-flyer and planar joints: their exponential map's Jacobian is not the identity
        self.multi_dof = any(j.nv > 1 for j in system.model.joints[1:])

    def __call__(self, idx: np.ndarray, s: float, d: np.ndarray, v: np.ndarray):
        sysm, model, data = self.system, self.model, self.data
        q0 = self.q0[idx]
        u = self.u0[idx] + s * self.du[idx]
        if self.euclid:
            q = q0 + d
            disp = q - sysm.q_rest
        else:
            q = np.array([pin.integrate(model, a, b) for a, b in zip(q0, d, strict=True)])
            disp = np.array([sysm.elastic_displacement(qi) for qi in q])
        acc = np.empty_like(v)
        if self.closed:
            for i in range(len(idx)):
                acc[i] = constrained_dynamics(sysm, data, q[i], v[i], u[i])[0]
        else:
            tau = u @ sysm.A.T - sysm.K * disp - sysm.D * v
            if native.available():
                acc = native.aba(model, data, q, v, tau)
            else:
                for i in range(len(idx)):
                    acc[i] = pin.aba(model, data, q[i], v[i], tau[i])
        if not self.multi_dof:  # 1-DOF joints: the tangent coordinates integrate v
            return v, acc
        dd = np.array(
            [
                np.linalg.solve(pin.dIntegrate(model, a, b, pin.ARG1), c)
                for a, b, c in zip(q0, d, v, strict=True)
            ]
        )
        return dd, acc


def _rk4(f: _Batch, idx: np.ndarray, v0: np.ndarray, h: np.ndarray, m: int):
    """RK4 with ``m`` sub-steps over the intervals ``idx`` (steps ``h``, (len(idx),) [s])
    from ``δ = 0``, ``v = v0``; returns the end ``(δ, v)``."""
    d = np.zeros_like(v0)
    v = v0.copy()
    dt = (h / m)[:, None]
    for i in range(m):
        s0 = i / m
        k1 = f(idx, s0, d, v)
        k2 = f(idx, s0 + 0.5 / m, d + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1])
        k3 = f(idx, s0 + 0.5 / m, d + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1])
        k4 = f(idx, s0 + 1.0 / m, d + dt * k3[0], v + dt * k3[1])
        d = d + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return d, v


def defects(
    system: System,
    t: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
    rates: np.ndarray | None = None,
) -> np.ndarray:
    """Per-interval defects ``δ_k = (q̃_{k+1} ⊖ q_{k+1}, ṽ_{k+1} − v_{k+1})`` (N-1, 2 nv)
    [m or rad, m/s or rad/s]: the true dynamics from the planned state at ``t_k`` under
    the planned (piecewise linear) controls, against the planned state at ``t_{k+1}``.
    ``inf`` on an interval whose RK4 diverged even at MAX_SUBSTEPS sub-steps (modes
    faster than about ``2.8 MAX_SUBSTEPS / h_k``, which the plan cannot resolve either).

    ``rates`` (N-1,) [1/s]: the largest ``|λ|`` of the linearized dynamics on each
    interval, if known; an interval with ``h_k rates_k >= UNRESOLVED_STEP * MAX_SUBSTEPS``
    is ``inf`` without being integrated."""
    with np.errstate(over="ignore", invalid="ignore"):
        out = _defects(system, t, q, v, u, rates)
    out[~np.all(np.isfinite(out), axis=1)] = np.inf
    return out


def _defects(
    system: System, t: np.ndarray, q: np.ndarray, v: np.ndarray, u: np.ndarray, rates: np.ndarray | None
) -> np.ndarray:
    t, q, v, u = (np.asarray(a, dtype=float) for a in (t, q, v, u))
    N = len(t)
    if system.is_euclidean:
        planned_d = q[1:] - q[:-1]
    else:
        planned_d = np.array([pin.difference(system.model, a, b) for a, b in zip(q[:-1], q[1:], strict=True)])
    planned = np.concatenate([planned_d, v[1:]], axis=1)
    floor = 1e-14 * (1 + np.abs(planned))
    f = _Batch(system, q[:-1], u[:-1], u[1:])
    h = np.diff(t)
    out = np.empty((N - 1, 2 * system.nv))
    todo = np.arange(N - 1)
    if rates is not None:
        hopeless = h * np.asarray(rates, dtype=float) >= UNRESOLVED_STEP * MAX_SUBSTEPS
        out[hopeless] = np.inf
        todo = todo[~hopeless]
    m = 2
    prev = np.concatenate(_rk4(f, todo, v[todo], h[todo], m), axis=1) - planned[todo]
    while len(todo):
        m *= 2
        cur = np.concatenate(_rk4(f, todo, v[todo], h[todo], m), axis=1) - planned[todo]
        done = np.all(np.abs(cur - prev) <= SUBSTEP_RTOL * np.abs(cur) + floor[todo], axis=1)
        if m >= MAX_SUBSTEPS:
            done[:] = True
        out[todo[done]] = cur[done]
        todo, prev = todo[~done], cur[~done]
    return out
