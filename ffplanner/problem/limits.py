"""Inequality limits and rest boundary conditions of the planning problem.

Limits are simple bounds on node variables, imposed at every node ``k = 1..N``:

- actuator efforts ``u_i`` [N or N m] (from the task, or the URDF ``effort`` limits
  of the actuated joints);
- joint positions ``q_j`` [rad or m] of 1-DOF joints (task, or URDF ``lower``/``upper``);
- joint velocities ``v_j`` [rad/s or m/s] (task, or URDF ``velocity`` limits).

ProxSuite's sparse backend has no box constraints, so every bound becomes one row of
the inequality matrix ``C`` of the NLP (``l ≤ C x ≤ u``, one unit entry per row).
Infinite bounds on both sides produce no row.

Rest boundary conditions (:class:`Rest`) are equality rows ``v_1 = 0`` and/or
``v_N = 0`` (the machine at rest at the start/end of the horizon); see
:mod:`ffplanner.transcription.nlp`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from ffplanner.config import Section, check_number
from ffplanner.errors import ConfigError, UnknownNameError

_log = logging.getLogger(__name__)

KINDS = ("effort", "position", "velocity")
_BLOCK = {"effort": "u", "position": "q", "velocity": "v"}


@dataclass(frozen=True)
class Bound:
    """One simple bound ``lower ≤ z ≤ upper`` on a named actuator or joint.

    Attributes:
        kind: ``"effort"``, ``"position"`` or ``"velocity"``.
        name: actuator (= actuated joint) name for efforts, joint name otherwise.
        lower, upper: bounds in SI units (``±inf`` for none).
        source: ``"task"`` or ``"urdf"`` (for messages and the result summary).
        during: ``(t_start, t_end)`` [s]: the bound applies at the nodes with
            ``t_start ≤ t_k ≤ t_end`` only (default: the whole horizon).
    """

    kind: str
    name: str
    lower: float
    upper: float
    source: str = "task"
    during: tuple[float, float] | None = None


@dataclass(frozen=True)
class Limits:
    """The problem's inequality limits.

    Attributes:
        bounds: explicit bounds (from the task or the API).
        from_urdf: kinds (subset of ``effort``, ``position``, ``velocity``) taken from
            the URDF for the joints that have no explicit bound of that kind.
    """

    bounds: tuple[Bound, ...] = ()
    from_urdf: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for kind in self.from_urdf:
            if kind not in KINDS:
                raise ConfigError(
                    f"got '{kind}'", field="limits.from_urdf", expected="a subset of " + ", ".join(KINDS)
                )
        for b in self.bounds:
            _check_bound(b, field=f"limits.{b.kind}.{b.name}")

    @property
    def empty(self) -> bool:
        return not self.bounds and not self.from_urdf

    def resolve(self, system) -> list[Bound]:
        """The bounds that apply to ``system``, validated (names, 1-DOF joints), with
        the URDF ones added where asked; bounds infinite on both sides dropped.

        Raises:
            UnknownNameError: an actuator or joint not in the system.
            ConfigError: a multi-DOF joint with a position/velocity bound, lower > upper.
        """
        out: list[Bound] = []
        given = {(b.kind, b.name) for b in self.bounds}
        for b in self.bounds:
            _check_name(system, b)
            out.append(b)
        model = system.model
        for kind in self.from_urdf:
            names = list(system.actuated) if kind == "effort" else system.joint_names
            for name in names:
                if (kind, name) in given:
                    continue
                jm = model.joints[model.getJointId(name)]
                if jm.nv != 1 or (kind == "position" and jm.nq != 1):
                    continue  # continuous / multi-DOF joints: no scalar URDF limit
                if kind == "effort":
                    e = float(model.effortLimit[jm.idx_v])
                    lo, hi = -e, e
                elif kind == "velocity":
                    vmax = float(model.velocityLimit[jm.idx_v])
                    lo, hi = -vmax, vmax
                else:
                    lo = float(model.lowerPositionLimit[jm.idx_q])
                    hi = float(model.upperPositionLimit[jm.idx_q])
                if not (np.isfinite(lo) or np.isfinite(hi)) or abs(lo) > 1e300 or abs(hi) > 1e300:
                    continue
                if kind in ("effort", "velocity") and hi <= 0.0:
                    _log.warning("URDF %s limit of joint '%s' is %g: ignored", kind, name, hi)
                    continue
                if kind == "position" and lo >= hi:  # e.g. lower="0" upper="0": unset
                    _log.warning("URDF position limits of joint '%s' are [%g, %g]: ignored", name, lo, hi)
                    continue
                b = Bound(kind, name, lo, hi, "urdf")
                _check_bound(b, field=f"URDF <limit> of joint '{name}'")
                out.append(b)
        return [b for b in out if np.isfinite(b.lower) or np.isfinite(b.upper)]


def _check_bound(b: Bound, field: str, file: Any = None) -> None:
    if b.kind not in KINDS:
        raise ConfigError(
            f"unknown limit kind '{b.kind}'", file=file, field=field, expected="one of " + ", ".join(KINDS)
        )
    for v in (b.lower, b.upper):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
            raise ConfigError(f"got {v!r}", file=file, field=field, expected="numbers")
    if b.lower > b.upper:
        raise ConfigError(
            f"lower bound {b.lower:g} > upper bound {b.upper:g}",
            file=file,
            field=field,
            expected="lower <= upper",
        )
    if b.during is not None and (len(b.during) != 2 or b.during[0] > b.during[1]):
        raise ConfigError(
            f"got during = {b.during!r}",
            file=file,
            field=field,
            expected="[t_start, t_end] with t_start <= t_end",
        )


def _check_name(system, b: Bound) -> None:
    field_ = f"limits.{b.kind}.{b.name}"
    if b.kind == "effort":
        if b.name not in system.actuated:
            raise UnknownNameError("actuator", b.name, system.actuated, field=field_)
        return
    if b.name not in system.joint_names:
        raise UnknownNameError("joint", b.name, system.joint_names, field=field_)
    jm = system.model.joints[system.model.getJointId(b.name)]
    if jm.nv != 1 or (b.kind == "position" and jm.nq != 1):
        raise ConfigError(
            f"joint '{b.name}' has nq = {jm.nq}, nv = {jm.nv}",
            field=field_,
            expected="a 1-DOF revolute or prismatic joint",
        )


@dataclass(frozen=True)
class Rest:
    """Optional rest boundary conditions: velocities zero at the first node
    (``start``) and/or the last node (``end``) — of all coordinates
    (``coordinates="all"``) or of the passive joints only (``"passive"``).

    Measured on the serial case (N = 60): ``start`` with all coordinates converges in 4
    iterations; ``end`` with all coordinates does not (forcing the discrete actuated
    velocities of the generalized-α scheme to zero at the last node excites its
    spurious mode: QP steps of 1e5 in ``qdd``); use ``coordinates="passive"`` there.
    The transcription leaves out rows that other rows already imply (loop closures,
    stabilized servo rows; on a closed-loop machine the end rows cover its internal
    motion only): docs/solver.md, "Rows that would repeat others".

    With exact servo constraints the internal (zero) dynamics is autonomous while the
    outputs are held, so each condition removes freedom from the pre-/post-actuation
    phases; with both on a non-minimum-phase machine the solution is (nearly) unique.
    """

    start: bool = False
    end: bool = False
    coordinates: str = "all"
    #: the last node's coordinates when they differ from the first's (``None``: the same);
    #: a start at rest in static equilibrium and a free actuated end is ``coordinates="all"``,
    #: ``end_coordinates="passive"``
    end_coordinates: str | None = None

    def __post_init__(self) -> None:
        for name in ("coordinates", "end_coordinates"):
            value = getattr(self, name)
            if value not in ("all", "passive") and not (name == "end_coordinates" and value is None):
                raise ConfigError(f"got {value!r}", field=f"rest.{name}", expected="all or passive")

    def at(self, end: bool) -> str:
        """Which coordinates rest at the first (``end=False``) or the last node."""
        return (self.end_coordinates or self.coordinates) if end else self.coordinates


@dataclass
class InequalityRows:
    """``lower ≤ C x ≤ upper`` with one row per bound and node.

    Attributes:
        C: sparse (n_in, n) matrix over the tangent variables.
        lower, upper: (n_in,) bounds.
        labels: one ``(kind, name, node)`` per row.
        bounds: the resolved bounds.
    """

    C: sp.csc_matrix
    lower: np.ndarray
    upper: np.ndarray
    labels: list[tuple[str, str, int]] = field(default_factory=list)
    bounds: list[Bound] = field(default_factory=list)
    C_store: sp.csc_matrix | None = None

    @property
    def store_matrix(self) -> sp.csc_matrix:
        """The same rows over the *stored* iterate (``q`` with ``nq`` entries per node):
        ``C_store x`` are the bounded values; equal to ``C`` when ``nq = nv``."""
        return self.C if self.C_store is None else self.C_store

    @property
    def n_in(self) -> int:
        return int(self.C.shape[0])


def inequality_rows(nlp, limits: Limits | None) -> InequalityRows:
    """Build the inequality rows of ``limits`` for the transcription ``nlp``: ``C`` over
    the tangent step (the QP) and ``C_store`` over the stored iterate (bounded values;
    they differ when ``nq ≠ nv``). Position bounds exist for 1-DOF joints with ``nq = 1``
    only, so every bounded value is linear in the stored iterate."""
    layout = nlp.layout
    n = layout.n
    empty = InequalityRows(
        sp.csc_matrix((0, n)), np.zeros(0), np.zeros(0), C_store=sp.csc_matrix((0, layout.n_store))
    )
    if limits is None or limits.empty:
        return empty
    sys_ = nlp.system
    bounds = limits.resolve(sys_)
    if not bounds:
        return empty
    model = sys_.model
    cols, scols, lo, hi, labels = [], [], [], [], []
    for b in bounds:
        block = _BLOCK[b.kind]
        if b.kind == "effort":
            idx = sidx = sys_.actuated.index(b.name)
        else:
            jm = model.joints[model.getJointId(b.name)]
            idx = jm.idx_v
            sidx = jm.idx_q if b.kind == "position" else jm.idx_v
        nodes = np.arange(layout.N)
        if b.during is not None:
            tol = 1e-9 * max(1.0, float(nlp.t[-1]))
            nodes = nodes[(nlp.t >= b.during[0] - tol) & (nlp.t <= b.during[1] + tol)]
        cols.append(layout.cols(block, idx + 1)[nodes, idx])
        scols.append(layout.store_cols(block, sidx + 1)[nodes, sidx])
        lo.append(np.full(len(nodes), b.lower))
        hi.append(np.full(len(nodes), b.upper))
        labels += [(b.kind, b.name, int(k)) for k in nodes]
    colv = np.concatenate(cols)
    m = len(colv)
    C = sp.csc_matrix((np.ones(m), (np.arange(m), colv)), shape=(m, n))
    C_store = sp.csc_matrix((np.ones(m), (np.arange(m), np.concatenate(scols))), shape=(m, layout.n_store))
    # ProxSuite wants finite numbers; ±1e20 acts as "no bound"
    lower = np.maximum(np.concatenate(lo), -1e20)
    upper = np.minimum(np.concatenate(hi), 1e20)
    _log.debug("%d inequality rows from %d bounds", m, len(bounds))
    return InequalityRows(C, lower, upper, labels, bounds, C_store)


def parse_limits(sec: Section, system) -> Limits:
    """Read the task's ``limits:`` section.

    Format (every part optional)::

        limits:
          effort: {cart_x: 80.0, joint1: [-150.0, 120.0]}   # symmetric or [lower, upper]
          velocity: {joint2: [null, 2.0]}                   # null: no bound on that side
          position: {joint3: [-0.2, 0.2]}
          velocity: {joint1: 3.0}
          effort:   {joint2: {bound: 0.05, during: [0.0, 0.1]}}   # on some nodes only
          from_urdf: [effort]        # URDF limits for the joints not listed

    Raises:
        ConfigError / UnknownNameError: naming the file and field.
    """
    sec.check_keys(list(KINDS) + ["from_urdf"])
    bounds = []
    for kind in KINDS:
        if kind not in sec:
            continue
        ks = sec.section(kind)
        for name in ks.keys():
            fld = ks.field(name)
            raw = ks.raw(name)
            during = None
            if isinstance(raw, Mapping):  # {bound: x | [lower, upper], during: [t0, t1]}
                bs = ks.section(name)
                bs.check_keys(["bound", "during"])
                if "during" in bs:
                    t0, t1 = bs.vector("during", size=2)
                    during = (t0, t1)
                raw, fld = bs.raw("bound"), bs.field("bound")
            if isinstance(raw, (list, tuple)):  # [lower, upper]; null = no bound on that side
                if len(raw) != 2:
                    raise ConfigError(
                        f"got {len(raw)} values",
                        file=sec.file,
                        field=fld,
                        expected="[lower, upper] (null for none)",
                    )
                lo = -math.inf if raw[0] is None else check_number(raw[0], sec.file, f"{fld}[0]")
                hi = math.inf if raw[1] is None else check_number(raw[1], sec.file, f"{fld}[1]")
            else:
                val = check_number(raw, sec.file, fld, low=0.0, low_open=True)
                lo, hi = -val, val
            b = Bound(kind, name, lo, hi, during=during)
            _check_bound(b, field=fld, file=sec.file)
            try:
                _check_name(system, b)
            except UnknownNameError as exc:
                raise UnknownNameError(exc.kind, exc.name, exc.valid, file=sec.file, field=fld) from None
            except ConfigError as exc:
                raise ConfigError(exc.message, file=sec.file, field=fld, expected=exc.expected) from None
            bounds.append(b)
    from_urdf = tuple(sec.strings("from_urdf", []))
    for i, kind in enumerate(from_urdf):
        if kind not in KINDS:
            raise sec.error(f"from_urdf[{i}]", f"got '{kind}'", expected="a subset of " + ", ".join(KINDS))
    return Limits(tuple(bounds), from_urdf)


def parse_rest(raw: Any, file: Any) -> Rest:
    """Read the task's ``rest: {start: bool|all|passive, end: bool|all|passive,
    coordinates: all|passive}`` (a string for ``start`` or ``end`` turns that end on with
    its own coordinates)."""
    sec = Section(raw if isinstance(raw, Mapping) else raw, file, "rest")
    sec.check_keys(["start", "end", "coordinates"])
    coords = sec.string("coordinates", "all", choices=["all", "passive"])
    ends: dict[str, str | None] = {}
    on: dict[str, bool] = {}
    for key in ("start", "end"):
        if isinstance(sec.raw(key, False), str):
            ends[key] = sec.string(key, choices=["all", "passive"])
            on[key] = True
        else:
            ends[key] = None
            on[key] = sec.boolean(key, False)
    start_coords = ends["start"] or coords
    end_coords = ends["end"] or coords
    return Rest(on["start"], on["end"], start_coords, None if end_coords == start_coords else end_coords)


def violation(rows: InequalityRows, x: np.ndarray) -> float:
    """Largest bound violation of the stored iterate ``x``; 0 when none."""
    if rows.n_in == 0:
        return 0.0
    Cx = rows.store_matrix @ x
    return float(max(np.max(rows.lower - Cx, initial=0.0), np.max(Cx - rows.upper, initial=0.0)))


def worst_bound(rows: InequalityRows, x: np.ndarray, t: np.ndarray, tol: float = 1e-9) -> str | None:
    """A sentence naming the most violated bound of the stored iterate ``x`` (``None``
    when all hold to ``tol``): kind, name, node, time [s], value and bound."""
    if rows.n_in == 0:
        return None
    Cx = rows.store_matrix @ x
    over = np.maximum(rows.lower - Cx, Cx - rows.upper)
    i = int(np.argmax(over))
    if over[i] <= tol:
        return None
    kind, name, k = rows.labels[i]
    return (
        f"{kind} limit of '{name}' violated by {over[i]:.4g} at node {k} "
        f"(t = {t[k]:.4f} s): value {Cx[i]:.6g}, bounds [{rows.lower[i]:.6g}, "
        f"{rows.upper[i]:.6g}]"
    )
