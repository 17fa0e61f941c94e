"""Time-varying LQR about a plan: the backward Riccati recursion on the discretized
linearization (:mod:`ffplanner.analysis.linearization`), its weights from the plan's
scale, and the tracking gains the replays and the accuracy estimate use."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffplanner.analysis.linearization import Linearization, discretize
from ffplanner.errors import ConfigError
from ffplanner.model.system import System


def _stack(w: np.ndarray, n: int, shape: tuple[int, int], name: str) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    if w.shape == shape:
        return np.broadcast_to(w, (n, *shape))
    if w.shape == (n, *shape):
        return w
    raise ConfigError(
        f"got shape {w.shape}", field=name, expected=f"{shape} or {(n, *shape)} (one per interval)"
    )


def tvlqr(phi: np.ndarray, gamma: np.ndarray, Q: np.ndarray, R: np.ndarray, Qf: np.ndarray) -> np.ndarray:
    """Discrete-time time-varying LQR by the backward Riccati recursion.

    Minimizes ``Σ_k (x_kᵀ Q x_k + δu_kᵀ R δu_k) + x_Nᵀ Q_f x_N`` subject to
    ``x_{k+1} = Φ_k x_k + Γ_k δu_k``; the feedback is ``δu_k = −K_k x_k``, i.e.
    ``u = u_ff − K (x − x_plan)``.

    Args:
        phi: (N − 1, nx, nx); gamma: (N − 1, nx, nu) (from :func:`discretize`).
        Q: (nx, nx) or (N − 1, nx, nx) state weights; R: (nu, nu) or (N − 1, nu, nu),
            positive definite; Qf: (nx, nx) terminal weight.

    Returns:
        ``K`` (N, nu, nx): one gain per node; the last node, which starts no interval,
        repeats the gain of the last interval.

    Raises:
        ConfigError: shapes that do not fit, or an ``R`` that is not positive definite.
    """
    phi, gamma = np.asarray(phi, dtype=float), np.asarray(gamma, dtype=float)
    if (
        phi.ndim != 3
        or gamma.ndim != 3
        or phi.shape[0] != gamma.shape[0]
        or phi.shape[1] != phi.shape[2]
        or gamma.shape[1] != phi.shape[1]
    ):
        raise ConfigError(
            f"got Phi {phi.shape}, Gamma {gamma.shape}",
            field="Phi, Gamma",
            expected="(N-1, nx, nx) and (N-1, nx, nu)",
        )
    m, nx, nu = gamma.shape
    Qs = _stack(Q, m, (nx, nx), "Q")
    Rs = _stack(R, m, (nu, nu), "R")
    P = np.asarray(Qf, dtype=float)
    if P.shape != (nx, nx):
        raise ConfigError(f"got shape {P.shape}", field="Qf", expected=f"({nx}, {nx})")
    K = np.empty((m + 1, nu, nx))
    for k in range(m - 1, -1, -1):
        G, F = gamma[k], phi[k]
        S = Rs[k] + G.T @ P @ G
        try:
            cho = sla.cho_factor(0.5 * (S + S.T))
        except np.linalg.LinAlgError:
            raise ConfigError(
                f"R + Gamma^T P Gamma is not positive definite at interval {k}",
                field="R",
                expected="a positive definite control weight",
            ) from None
        K[k] = sla.cho_solve(cho, G.T @ P @ F)
        P = Qs[k] + F.T @ P @ (F - G @ K[k])
        P = 0.5 * (P + P.T)
    K[m] = K[m - 1]
    return K


@dataclass(frozen=True)
class LQRWeights:
    """Bryson-type weights of the LQR replay: a deviation of ``position`` in any
    coordinate, or of ``velocity`` in any velocity, costs as much as a control of the
    plan's full scale.

    The defaults make a gentle feedback: it removes the exponential growth of an
    unstable open loop but does not track the plan tightly, so that the deviation
    left measures the feed-forward (docs/verification.md compares them with stiffer
    weights and with the PD of the replay).

    Attributes:
        position: coordinate deviation scale [rad or m] (``Q = 1/position²``).
        velocity: velocity deviation scale [rad/s or m/s] (``Q = 1/velocity²``).
        control_floor: fraction of the largest ``max |u_ff|`` below which an actuator's
            scale is not taken (an actuator that the plan leaves idle still gets a
            finite weight).
        terminal: ``Q_f = terminal · Q``.
    """

    position: float = 1.0
    velocity: float = 10.0
    control_floor: float = 1e-2
    terminal: float = 1.0

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "control_floor", "terminal"):
            val = getattr(self, name)
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not (np.isfinite(val) and val > 0)
            ):
                raise ConfigError(f"got {val!r}", field=name, expected="a number > 0")


def default_weights(
    system: System, u: np.ndarray, weights: LQRWeights | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Q, R, Qf)`` from the plan's scale: ``Q = diag(1/position², 1/velocity²)`` over the
    (nv coordinates, nv velocities), ``R = diag(1/u_scale²)`` with ``u_scale`` per actuator
    the plan's ``max |u_ff|`` (at least ``control_floor`` times the largest), and
    ``Q_f = terminal · Q``: a full-scale control is worth a deviation of ``position``.

    Args:
        u: (N, nu) planned controls [N or N m].
    """
    w = weights or LQRWeights()
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != system.nu:
        raise ConfigError(f"got shape {u.shape}", field="u", expected=f"(N, {system.nu})")
    scale = np.abs(u).max(axis=0) if len(u) else np.zeros(system.nu)
    top = float(scale.max()) if scale.size else 0.0
    scale = np.maximum(scale, max(w.control_floor * top, 1e-9))
    nv = system.nv
    Q = np.diag(np.concatenate([np.full(nv, w.position**-2), np.full(nv, w.velocity**-2)]))
    return Q, np.diag(scale**-2), w.terminal * Q


def tracking_gains(
    lin: Linearization, system: System, u: np.ndarray, weights: LQRWeights | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """TV-LQR gains about a plan with :func:`default_weights`, and the closed loop's
    transition matrices.

    Returns:
        ``K`` (N, nu, 2 nv) of :func:`tvlqr` (``u = u_ff − K x``; the replay interpolates
        it linearly between the nodes, as it does ``u_ff``), and ``Φ_k − Γ_k K_k``
        (N − 1, 2 nv, 2 nv), the discrete closed loop.
    """
    phi, gam = discretize(lin)
    Q, R, Qf = default_weights(system, u, weights)
    K = tvlqr(phi, gam, Q, R, Qf)
    return K, phi - gam @ K[:-1]


# ------------------------------------------------------------------ stability
