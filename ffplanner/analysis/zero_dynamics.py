"""Pre-/post-actuation helper: the linearized zero dynamics at the start and end.

With the outputs held fixed (``y(q) = const``) the motion left to the machine is its
*internal* (zero) dynamics. Linearized at a configuration ``q₀`` at rest, in the
coordinates ``δq = N ξ`` with ``N`` an orthonormal basis of ``null(∂y/∂q)``, and
projected on the unactuated directions ``B⊥`` (an orthonormal basis of ``null(Aᵀ)``,
so that ``B⊥ A u = 0``)::

    B⊥ M N ξ̈ + B⊥ D N ξ̇ + B⊥ K N ξ = 0,

with ``M`` the mass matrix, ``D = ∂r/∂v`` (damping; Coriolis terms vanish at rest) and
``K = ∂r/∂q`` (springs + gravity) from :meth:`System.dynamics_derivatives`. Its
eigenvalues say how the non-causal parts of the bounded inverse decay: an eigenvalue
``λ > 0`` (unstable) makes the inverse start ``~1/λ`` before the motion
(pre-actuation), ``Re λ < 0`` (stable) makes it go on ``~1/|Re λ|`` after it
(post-actuation). A non-minimum-phase machine has both (a saddle on the serial case,
paper Fig. 4c).

The eigenvalues are computed from the generalized eigenproblem of the first-order form
(no inverse of the projected mass matrix, which is singular when part of the internal
motion is fixed by the outputs' relative degree: those infinite eigenvalues are dropped).
Each eigenvalue is labelled with the mode it belongs to: a complex-conjugate pair and the
mirror pair of a saddle (``±λ``, matched by rank on each side) form one mode, numbered by
rising ``|λ|``; on a generated beam (:mod:`ffplanner.model.flexible`) the labels are ``beam mode k``,
otherwise ``mode k (<joint>)`` with the joint that dominates the shape.

The suggested durations are ``n_time_constants`` (default 5, a residual of
``e⁻⁵ ≈ 0.7 %``) of the slowest unstable mode at the start configuration (pre) and of
the slowest stable mode at the end configuration (post).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg as sla

from ffplanner.analysis.deflection import Deflection, check_deflection
from ffplanner.errors import FFPlannerError

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ZeroDynamics:
    """The linearized zero dynamics at one configuration.

    Attributes:
        eigenvalues: (2 n_z,) complex [1/s], sorted by real part.
        mass, damping, stiffness: the projected (n_z, n_z) matrices.
        marginal_tol: |Re λ| below this [1/s] counts as neither stable nor unstable.
    """

    eigenvalues: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    marginal_tol: float = 1e-9
    labels: tuple[str, ...] = ()

    def modes(self) -> list[dict]:
        """One entry per labelled mode: ``{"label", "eigenvalues": [[re, im], ...],
        "rate": min |λ| [1/s]}``, by rising rate."""
        out: dict[str, list[complex]] = {}
        for lab, e in zip(self.labels, self.eigenvalues, strict=True):
            out.setdefault(lab, []).append(complex(e))
        rows = [
            {
                "label": lab,
                "eigenvalues": [[e.real, e.imag] for e in evs],
                "rate": float(min(abs(e) for e in evs)),
            }
            for lab, evs in out.items()
        ]
        return sorted(rows, key=lambda r: r["rate"])

    @property
    def unstable(self) -> np.ndarray:
        """Eigenvalues with ``Re λ > 0`` [1/s]."""
        return self.eigenvalues[self.eigenvalues.real > self.marginal_tol]

    @property
    def stable(self) -> np.ndarray:
        """Eigenvalues with ``Re λ < 0`` [1/s]."""
        return self.eigenvalues[self.eigenvalues.real < -self.marginal_tol]

    @property
    def marginal(self) -> np.ndarray:
        return self.eigenvalues[np.abs(self.eigenvalues.real) <= self.marginal_tol]

    @property
    def is_saddle(self) -> bool:
        """At least one positive and one negative *real* eigenvalue."""
        real = np.abs(self.eigenvalues.imag) <= 1e-9 * np.maximum(1.0, np.abs(self.eigenvalues))
        ev = self.eigenvalues.real[real]
        return bool(np.any(ev > self.marginal_tol) and np.any(ev < -self.marginal_tol))

    @property
    def minimum_phase(self) -> bool:
        return len(self.unstable) == 0

    def pre_time_constant(self) -> float:
        """``1 / min Re λ⁺`` [s] (0 without unstable modes)."""
        u = self.unstable
        return 0.0 if len(u) == 0 else float(1.0 / np.min(u.real))

    def post_time_constant(self) -> float:
        """``1 / min |Re λ⁻|`` [s] (``inf`` with undamped modes, 0 without stable ones)."""
        if len(self.marginal):
            return math.inf
        s = self.stable
        return 0.0 if len(s) == 0 else float(1.0 / np.min(-s.real))


def zero_dynamics(system, q: np.ndarray) -> ZeroDynamics:
    """Linearize the zero dynamics of ``system`` at configuration ``q`` (at rest).

    Args:
        system: :class:`ffplanner.model.system.System`.
        q: configuration (nq,).

    Raises:
        FFPlannerError: the held outputs and the actuators do not leave a square
            internal dynamics (``nv − rank ∂y/∂q ≠ nv − rank A``).
    """
    nv = system.nv
    zero = np.zeros(nv)
    dq, dv, M = system.dynamics_derivatives(np.asarray(q, dtype=float), zero, zero)
    _, Jy = system.output_and_jacobian(q)
    G = system.A
    if system.nlam:
        # closed loops / DAE: the held outputs and the closures fix Jy δq = 0, B δq = 0;
        # actuator and constraint forces (A u + Bᵀλ) are projected out
        _, Bc = system.closure(q)
        Jy = np.vstack([Jy, Bc])
        G = np.hstack([system.A, Bc.T])
    N = sla.null_space(Jy) if Jy.shape[0] else np.eye(nv)
    Bp = sla.null_space(G.T).T if G.shape[1] else np.eye(nv)
    if N.shape[1] != Bp.shape[0]:
        raise FFPlannerError(
            f"the zero dynamics is not square: holding the outputs leaves {N.shape[1]} "
            f"free coordinate(s) but there are {Bp.shape[0]} unactuated direction(s) "
            "(the helper needs as many independent outputs as actuators)"
        )
    Mz, Dz, Kz = Bp @ M @ N, Bp @ dv @ N, Bp @ dq @ N
    nz = Mz.shape[0]
    if nz == 0:
        return ZeroDynamics(np.zeros(0, dtype=complex), Mz, Dz, Kz)
    ev, shapes = _eigen(Mz, Dz, Kz)
    order = np.argsort(ev.real)
    ev, shapes = ev[order], shapes[:, order]
    scale = max(1.0, float(np.max(np.abs(ev), initial=0.0)))
    labels = _labels(system, ev, N @ shapes)
    return ZeroDynamics(ev, Mz, Dz, Kz, marginal_tol=1e-9 * scale, labels=labels)


def _eigen(Mz: np.ndarray, Dz: np.ndarray, Kz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite eigenvalues of ``Mz ξ̈ + Dz ξ̇ + Kz ξ = 0`` and their shapes ``ξ`` (columns)."""
    nz = Mz.shape[0]
    eye, Z = np.eye(nz), np.zeros((nz, nz))
    ab, vec = sla.eig(
        np.block([[Z, eye], [-Kz, -Dz]]), np.block([[eye, Z], [Z, Mz]]), homogeneous_eigvals=True
    )
    alpha, beta = ab
    # |β| ≈ 0: an infinite eigenvalue (a direction without inertia), not a mode
    finite = np.abs(beta) > 1e-12 * np.maximum(np.abs(alpha), 1.0)
    ev = (alpha[finite] / beta[finite]).astype(complex)
    return ev, vec[:nz, finite]


def _labels(system, ev: np.ndarray, shapes: np.ndarray) -> tuple[str, ...]:
    """Group the eigenvalues into modes and name them (``beam mode k`` on a generated
    beam, else ``mode k (<joint>)`` with the joint dominating the shape).

    A complex eigenvalue goes with its conjugate; the internal dynamics of a mechanical
    system at rest mirrors its spectrum (``±λ`` without damping), so the k-th slowest
    right-half-plane group goes with the k-th slowest left-half-plane one (light damping
    shifts both without reordering them). Modes are numbered by their slowest ``|λ|``."""
    from ffplanner.model.flexible import beam_joints

    n = len(ev)
    scale = max(1.0, float(np.max(np.abs(ev), initial=0.0)))
    tol = 1e-7 * scale
    group = -np.ones(n, dtype=int)
    groups: list[list[int]] = []
    for i in np.argsort(np.abs(ev)):
        if group[i] >= 0:
            continue
        members = [int(i)]
        if abs(ev[i].imag) > tol:
            partner = [
                j for j in range(n) if group[j] < 0 and j != i and abs(ev[j] - np.conj(ev[i])) <= tol * 10
            ]
            members += partner[:1]
        for j in members:
            group[j] = len(groups)
        groups.append(members)
    rate = [min(abs(ev[j]) for j in g) for g in groups]
    side = [np.sign(ev[g[0]].real) if abs(ev[g[0]].real) > tol else 0.0 for g in groups]
    right = sorted((k for k in range(len(groups)) if side[k] > 0), key=lambda k: rate[k])
    left = sorted((k for k in range(len(groups)) if side[k] < 0), key=lambda k: rate[k])
    mode_of = {}
    for r, lft in zip(right, left, strict=False):
        mode_of[r] = mode_of[lft] = min(r, lft)
    for k in range(len(groups)):
        mode_of.setdefault(k, k)
    modes = sorted(set(mode_of.values()), key=lambda m: min(rate[k] for k in mode_of if mode_of[k] == m))
    number = {m: i + 1 for i, m in enumerate(modes)}
    beam = bool(beam_joints(system))
    names = system.coordinate_names
    labels = []
    for i in range(n):
        k = number[mode_of[group[i]]]
        if beam:
            labels.append(f"beam mode {k}")
        else:
            dom = int(np.argmax(np.abs(shapes[:, i])))
            labels.append(f"mode {k} ({names[dom]})" if dom < len(names) else f"mode {k}")
    return tuple(labels)


@dataclass(frozen=True)
class HorizonAdvice:
    """Suggested pre-/post-actuation durations from the zero dynamics.

    Attributes:
        start, end: zero dynamics at the first and last configuration.
        pre, post: suggested durations [s] (``n_time_constants`` time constants).
        n_time_constants: the multiple used.
        deflection: the rigid motion's largest quasi-static elastic deflection
            (:mod:`ffplanner.analysis.deflection`), checked with the advice.
    """

    start: ZeroDynamics
    end: ZeroDynamics
    pre: float
    post: float
    n_time_constants: float
    deflection: Deflection | None = None

    def as_dict(self) -> dict:
        def ev(z: ZeroDynamics) -> list[list[float]]:
            return [[float(e.real), float(e.imag)] for e in z.eigenvalues]

        return {
            "eigenvalues_start": ev(self.start),
            "eigenvalues_end": ev(self.end),
            "modes_start": self.start.modes(),
            "modes_end": self.end.modes(),
            "suggested_pre": self.pre,
            "suggested_post": self.post,
            "n_time_constants": self.n_time_constants,
            "deflection": None if self.deflection is None else self.deflection.as_dict(),
        }


def unstable_end_rate(record: dict[str, Any] | None) -> float | None:
    """The largest growth rate [1/s] of the zero dynamics at the end in a plan's record
    (``HorizonAdvice.as_dict``, ``Result.info.zero_dynamics``): ``0`` without an unstable
    mode there, ``None`` without a record."""
    if record is None:
        return None
    rates = [re for re, _ in record["eigenvalues_end"] if re > ZeroDynamics.marginal_tol]
    return max(rates, default=0.0)


def suggest_horizon(
    system, q_start: np.ndarray, q_end: np.ndarray, n_time_constants: float = 5.0
) -> HorizonAdvice:
    """Pre/post-actuation durations [s] from the zero dynamics at ``q_start``/``q_end``."""
    zs, ze = zero_dynamics(system, q_start), zero_dynamics(system, q_end)
    return HorizonAdvice(
        zs,
        ze,
        n_time_constants * zs.pre_time_constant(),
        n_time_constants * ze.post_time_constant(),
        n_time_constants,
    )


def check_horizon(
    nlp, x0: np.ndarray, n_time_constants: float = 5.0, warn_below: float = 0.6, rigid: bool = True
) -> HorizonAdvice | None:
    """Log a warning when the task's pre/post-actuation is shorter than ``warn_below``
    times the suggestion (default: 3 time constants, a residual of ``e⁻³ ≈ 5 %``).

    Args:
        nlp: the transcription (its horizon and system).
        x0: the initial iterate (the rigid guess gives the start/end configurations).
        rigid: ``x0`` is the rigid guess, along which the elastic deflection is checked
            (not a warm start's plan).

    Returns:
        the advice, with the rigid motion's elastic deflection (warned about when large,
        :func:`ffplanner.analysis.deflection.check_deflection`), or ``None`` when the zero
        dynamics is not defined for the system.
    """
    z = nlp.split(x0)
    try:
        adv = suggest_horizon(nlp.system, z["q"][0], z["q"][-1], n_time_constants)
    except (FFPlannerError, np.linalg.LinAlgError, ValueError) as exc:
        _log.debug("no zero-dynamics advice: %s", exc)
        return None
    hz = nlp.horizon
    for phase, chosen, want, zd in (
        ("pre", hz.pre, adv.pre, adv.start),
        ("post", hz.post, adv.post, adv.end),
    ):
        if not math.isfinite(want):
            _log.warning(
                "the zero dynamics at the %s has marginal eigenvalues (no decay: "
                "undamped or free-floating internal motion): no %s-actuation length "
                "makes the neglected part decay",
                "start" if phase == "pre" else "end",
                phase,
            )
        elif chosen < warn_below * want:
            _log.warning(
                "%s-actuation of %.3g s is short: the zero dynamics at the %s has "
                "eigenvalues %s 1/s; %g time constants give %.3g s (the neglected part "
                "decays only to ~%.1f %%)",
                phase,
                chosen,
                "start" if phase == "pre" else "end",
                np.array2string(zd.eigenvalues, precision=3),
                n_time_constants,
                want,
                100 * math.exp(-chosen / (want / n_time_constants)),
            )
    rest = nlp.problem.rest
    decaying = len(adv.end.stable) and adv.end.minimum_phase and not len(adv.end.marginal)
    if rest is not None and rest.end and decaying:
        # with the outputs held the internal motion is autonomous and decays: the end rows
        # can be met only through the start's transient, decayed over the whole horizon by
        # the slowest mode, and their conditioning grows like the inverse of that factor
        # (UR10 static: 2.2e-5, converges; Panda elastic with `end: passive` 7.9e-9 and Z1
        # 6.7e-22: every level stops)
        sigma = float(np.min(-adv.end.stable.real))
        _log.warning(
            "rest.end asks the %s velocities to vanish at the last node, but the zero "
            "dynamics at the end has no unstable mode (eigenvalues %s 1/s): only the "
            "start's transient can meet it, decayed over the %.3g s horizon to ~%.2g of "
            "itself, so the rows are nearly singular and the SQP may fail; drop 'end' from "
            "'rest' (with post-actuation of %.3g s the passive motion decays by itself to "
            "~%.1f %%)",
            rest.at(True),
            np.array2string(adv.end.eigenvalues, precision=3),
            hz.duration,
            math.exp(-sigma * hz.duration),
            hz.post,
            100 * math.exp(-hz.post / (adv.post / n_time_constants)) if adv.post > 0 else 0.0,
        )
    if _log.isEnabledFor(logging.INFO):  # formatting the eigenvalues costs more than the check
        _log.info(
            "zero dynamics: start %s, end %s 1/s; suggested pre %.3g s, post %.3g s",
            np.array2string(adv.start.eigenvalues, precision=3),
            np.array2string(adv.end.eigenvalues, precision=3),
            adv.pre,
            adv.post,
        )
    return replace(adv, deflection=check_deflection(nlp, x0)) if rigid else adv
