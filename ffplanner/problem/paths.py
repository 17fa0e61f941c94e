"""Prescribed output paths: geometric primitives, time laws and the reference ``y_d(t)``.

A :class:`PathShape` maps the path parameter ``s ∈ [0, 1]`` to a point; a :class:`TimeLaw`
maps the normalized motion time ``τ ∈ [0, 1]`` to ``s`` rest-to-rest; the
:class:`Reference` pads the motion with pre- and post-actuation phases in which the
output is held still, so ``y_d(t)`` is defined on the whole horizon ``[0, T]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ffplanner.errors import ConfigError


# ----------------------------------------------------------------- time laws
class TimeLaw:
    """A rest-to-rest law ``s(τ)`` with ``s(0) = 0``, ``s(1) = 1`` and vanishing
    derivatives at both ends. Subclasses give the polynomial coefficients."""

    name = "law"
    coefficients: tuple[float, ...] = ()

    def __call__(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, ds/dτ, d²s/dτ²)`` at ``τ`` (clipped to [0, 1])."""
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        c = np.polynomial.Polynomial(self.coefficients)
        return c(tau), c.deriv(1)(tau), c.deriv(2)(tau)


class Quintic(TimeLaw):
    """``s = 10τ³ − 15τ⁴ + 6τ⁵``: zero velocity and acceleration at both ends."""

    name = "quintic"
    coefficients = (0, 0, 0, 10, -15, 6)


class Septic(TimeLaw):
    """``s = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷``: zero velocity, acceleration and jerk at both ends."""

    name = "septic"
    coefficients = (0, 0, 0, 0, 35, -84, 70, -20)


TIME_LAWS: dict[str, type[TimeLaw]] = {"quintic": Quintic, "septic": Septic}


def time_law(name: str) -> TimeLaw:
    """The time law called ``name`` (``quintic`` or ``septic``)."""
    try:
        return TIME_LAWS[name]()
    except KeyError:
        raise ConfigError(f"unknown time law '{name}'", expected="one of " + ", ".join(TIME_LAWS)) from None


# --------------------------------------------------------------------- paths
class PathShape:
    """Base class: a curve ``p(s)``, ``s ∈ [0, 1]``, of dimension ``dim``.

    ``timed`` paths (samples in time) carry their own timing over ``t_span`` [s] instead
    of following the time law."""

    dim: int
    timed: bool = False
    t_span: float = 0.0

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(p, dp/ds, d²p/ds²)``, each of shape (len(s), dim)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Line(PathShape):
    """Straight segment from ``start`` to ``end`` (any dimension) [m]."""

    start: tuple[float, ...]
    end: tuple[float, ...]

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.start)

    def evaluate(self, s):
        s = np.asarray(s, dtype=float)[:, None]
        a, b = np.asarray(self.start), np.asarray(self.end)
        p = a + s * (b - a)
        return p, np.broadcast_to(b - a, p.shape).copy(), np.zeros_like(p)


@dataclass(frozen=True)
class Arc(PathShape):
    """Planar circular arc of ``radius`` [m] about ``center`` from ``start_angle`` to
    ``end_angle`` [deg], angles measured from the first axis towards the second.
    For a 2-D output the point is ``center + r (cos φ, sin φ)``."""

    center: tuple[float, float]
    radius: float
    start_angle: float
    end_angle: float

    dim = 2

    def evaluate(self, s):
        s = np.asarray(s, dtype=float)
        a0, a1 = math.radians(self.start_angle), math.radians(self.end_angle)
        phi = a0 + s * (a1 - a0)
        dphi = a1 - a0
        c, sn = np.cos(phi), np.sin(phi)
        r = self.radius
        p = np.stack([self.center[0] + r * c, self.center[1] + r * sn], axis=1)
        dp = np.stack([-r * sn * dphi, r * c * dphi], axis=1)
        ddp = np.stack([-r * c * dphi**2, -r * sn * dphi**2], axis=1)
        return p, dp, ddp


@dataclass(frozen=True)
class Hold(PathShape):
    """A constant point (the output held still)."""

    point: tuple[float, ...]

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.point)

    def evaluate(self, s):
        n = len(np.atleast_1d(s))
        p = np.tile(np.asarray(self.point, dtype=float), (n, 1))
        return p, np.zeros_like(p), np.zeros_like(p)


@dataclass(frozen=True)
class Arc3(PathShape):
    """Circular arc in 3-D (or any dimension ≥ 2): ``center + r (cos φ e₁ + sin φ e₂)``
    with ``e₁``, ``e₂`` the orthonormalized ``axes`` (Gram–Schmidt), ``φ`` from
    ``start_angle`` to ``end_angle`` [deg]. Radius [m]."""

    center: tuple[float, ...]
    radius: float
    start_angle: float
    end_angle: float
    axes: tuple[tuple[float, ...], tuple[float, ...]]

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.center)

    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        e1 = np.asarray(self.axes[0], dtype=float)
        e1 = e1 / np.linalg.norm(e1)
        e2 = np.asarray(self.axes[1], dtype=float)
        e2 = e2 - (e2 @ e1) * e1
        return e1, e2 / np.linalg.norm(e2)

    def evaluate(self, s):
        s = np.asarray(s, dtype=float)[:, None]
        e1, e2 = self.basis()
        a0, a1 = math.radians(self.start_angle), math.radians(self.end_angle)
        phi = a0 + s * (a1 - a0)
        w = a1 - a0
        c, sn = np.cos(phi), np.sin(phi)
        r = self.radius
        p = np.asarray(self.center) + r * (c * e1 + sn * e2)
        dp = r * w * (-sn * e1 + c * e2)
        ddp = -r * w**2 * (c * e1 + sn * e2)
        return p, dp, ddp


class Spline(PathShape):
    """C² cubic spline through waypoints (any dimension), parameterized by normalized
    cumulative chord length (``s = 0`` at the first point, 1 at the last).

    Args:
        points: (m, dim) waypoints [m or rad], m ≥ 2, consecutive points distinct.
        bc: SciPy ``CubicSpline`` end condition: ``"natural"`` (default; zero second
            derivative at the ends) or ``"not-a-knot"``.
        knots: parameter values of the points (strictly increasing, normalized to
            [0, 1]); default: chord length.
    """

    def __init__(self, points, bc: str = "natural", knots=None) -> None:
        from scipy.interpolate import CubicSpline

        P = np.asarray(points, dtype=float)
        if P.ndim != 2 or P.shape[0] < 2:
            raise ConfigError(
                f"got shape {P.shape}", field="points", expected="at least 2 points of equal dimension"
            )
        if knots is None:
            seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
            if np.any(seg <= 0):
                raise ConfigError(
                    "two consecutive waypoints coincide",
                    field="points",
                    expected="distinct consecutive points",
                )
            u = np.concatenate([[0.0], np.cumsum(seg)])
        else:
            u = np.asarray(knots, dtype=float)
            if u.shape != (P.shape[0],) or np.any(np.diff(u) <= 0):
                raise ConfigError("knots must increase strictly, one per point", field="knots")
        u = (u - u[0]) / (u[-1] - u[0])
        if P.shape[0] == 2:
            bc = "not-a-knot"  # a straight segment
        self.points = P
        self.knots = u
        self._cs = CubicSpline(u, P, axis=0, bc_type=bc)
        self.dim = P.shape[1]

    def evaluate(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        return self._cs(s), self._cs(s, 1), self._cs(s, 2)


class Samples(Spline):
    """Output values sampled in a CSV file: first column the sample time or parameter,
    the others the values (one per output component), interpolated by a C² cubic
    spline.

    ``timing="law"``: the first column only orders the samples; it is normalized to
    the path parameter ``s ∈ [0, 1]`` and the task's time law runs along it.
    ``timing="time"``: the first column is the time since the start of the motion [s];
    it must span exactly the motion duration and the time law is not used.
    """

    def __init__(self, table: np.ndarray, timing: str = "law", source: str | None = None) -> None:
        T = np.asarray(table, dtype=float)
        if T.ndim != 2 or T.shape[0] < 2 or T.shape[1] < 2:
            raise ConfigError(
                f"got a table of shape {T.shape}", file=source, expected="at least 2 rows of (t, values...)"
            )
        if np.any(np.diff(T[:, 0]) <= 0):
            raise ConfigError("the first column must increase strictly", file=source)
        if timing not in ("law", "time"):
            raise ConfigError(f"got {timing!r}", file=source, field="timing", expected="law or time")
        super().__init__(T[:, 1:], bc="not-a-knot" if T.shape[0] < 4 else "natural", knots=T[:, 0])
        self.timed = timing == "time"
        self.t_span = float(T[-1, 0] - T[0, 0])
        self.source = source

    @classmethod
    def from_csv(cls, path, timing: str = "law") -> Samples:
        """Read ``path`` (comma-separated; lines starting with ``#`` and one header
        line of non-numbers are skipped)."""
        from pathlib import Path as FsPath

        path = FsPath(path)
        if not path.is_file():
            raise ConfigError("CSV file not found", file=path)
        rows = []
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            try:
                rows.append([float(x) for x in line.split(",")])
            except ValueError:
                if rows or i > 1:
                    raise ConfigError(f"line {i + 1}: not numbers: {line!r}", file=path) from None
        if len({len(r) for r in rows}) > 1:
            raise ConfigError("rows have different numbers of columns", file=path)
        return cls(np.array(rows), timing, source=str(path))


PATH_TYPES: dict[str, type[PathShape]] = {
    "line": Line,
    "arc": Arc,
    "hold": Hold,
    "spline": Spline,
    "csv": Samples,
}


# ------------------------------------------------------------------- horizon
@dataclass(frozen=True)
class Horizon:
    """Pre-actuation, motion and post-actuation durations [s] and the time grid.

    Without ``grid`` the grid is uniform: ``t_k = k h``, ``k = 0..N-1``,
    ``h = T/(N-1)``, ``T = pre + motion + post``. With ``grid`` (node times [s], from 0 to
    T, strictly increasing, ``nodes`` of them) each interval has its own step
    ``h_k = t_{k+1} - t_k``, as grid refinement makes them (docs/accuracy.md).
    """

    pre: float
    motion: float
    post: float
    nodes: int
    grid: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        n = self.nodes
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3:
            raise ConfigError(f"got {n!r}", field="horizon.nodes", expected="an integer >= 3")
        for name in ("pre", "post"):
            if getattr(self, name) < 0:
                raise ConfigError(
                    f"got {getattr(self, name)}", field=f"horizon.{name}", expected="a duration >= 0 s"
                )
        if self.motion <= 0:
            raise ConfigError(f"got {self.motion}", field="horizon.motion", expected="a duration > 0 s")
        if self.grid is not None:
            g = np.asarray(self.grid, dtype=float)
            T = self.duration
            if (
                g.ndim != 1
                or len(g) != self.nodes
                or not np.all(np.isfinite(g))
                or abs(g[0]) > 1e-12 * T
                or abs(g[-1] - T) > 1e-12 * T
                or not np.all(np.diff(g) > 0)
            ):
                raise ConfigError(
                    f"a grid of {g.size} times",
                    field="horizon.grid",
                    expected=f"{self.nodes} strictly increasing times from 0 to {T:g} s",
                )

    @property
    def duration(self) -> float:
        return self.pre + self.motion + self.post

    @property
    def motion_end(self) -> float:
        """When the path stops moving [s]: after the pre-actuation and the motion."""
        return self.pre + self.motion

    @property
    def uniform(self) -> bool:
        """Whether the grid is the uniform one (no explicit ``grid``)."""
        return self.grid is None

    @property
    def step(self) -> float:
        """The mean step ``T/(N-1)`` [s] (the step of a uniform grid; see :attr:`steps`)."""
        return self.duration / (self.nodes - 1)

    @property
    def steps(self) -> np.ndarray:
        """The step of every interval, ``h_k = t_{k+1} - t_k`` [s], shape (N-1,)."""
        return np.diff(self.times)

    @property
    def times(self) -> np.ndarray:
        """Node times [s], shape (N,)."""
        if self.grid is None:
            return np.linspace(0.0, self.duration, self.nodes)
        t = np.array(self.grid, dtype=float)
        t[0], t[-1] = 0.0, self.duration
        return t

    def with_grid(self, times: np.ndarray | None) -> Horizon:
        """The same horizon on the node times ``times`` [s] (``None``: uniform)."""
        if times is None:
            return replace(self, grid=None)
        times = np.asarray(times, dtype=float)
        return replace(self, nodes=len(times), grid=tuple(float(x) for x in times))


class Reference:
    """The desired outputs over the horizon.

    Args:
        paths: one path per output, in the order of the system's outputs.
        law: the time law of the motion phase.
        horizon: pre/motion/post durations.
        extent: the fraction of the paths' travel the outputs make, from their start
            point: ``y_start + extent (y(t) − y_start)`` [-], in (0, 1]; 1 is the task
            (a smaller one is a step of the path continuation, docs/solver.md).
    """

    def __init__(self, paths: list[PathShape], law: TimeLaw, horizon: Horizon, extent: float = 1.0) -> None:
        if not 0.0 < extent <= 1.0:
            raise ConfigError(f"got {extent!r}", field="reference.extent", expected="0 < extent <= 1")
        self.paths = list(paths)
        self.law = law
        self.horizon = horizon
        self.extent = float(extent)
        self.dim = sum(p.dim for p in self.paths)
        for i, p in enumerate(self.paths):
            if p.timed and abs(p.t_span - horizon.motion) > 1e-9 * max(1.0, horizon.motion):
                raise ConfigError(
                    f"the samples span {p.t_span:g} s but the motion lasts {horizon.motion:g} s",
                    file=getattr(p, "source", None),
                    field=f"paths[{i}]",
                    expected="equal durations",
                )

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y_d, ẏ_d, ÿ_d)`` at times ``t`` [s], each (len(t), ny)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        hz = self.horizon
        tau = (t - hz.pre) / hz.motion
        inside = (tau > 0) & (tau < 1)
        s, ds, dds = self.law(tau)
        ds = np.where(inside, ds, 0.0) / hz.motion
        dds = np.where(inside, dds, 0.0) / hz.motion**2
        ys, yds, ydds = [], [], []
        for p in self.paths:
            if p.timed:  # samples in time: no time law
                sp_ = np.clip(tau, 0.0, 1.0)
                dsp = np.where(inside, 1.0, 0.0) / hz.motion
                pv, dp, ddp = p.evaluate(sp_)
                ys.append(pv)
                yds.append(dp * dsp[:, None])
                ydds.append(ddp * dsp[:, None] ** 2)
                continue
            pv, dp, ddp = p.evaluate(s)
            ys.append(pv)
            yds.append(dp * ds[:, None])
            ydds.append(ddp * ds[:, None] ** 2 + dp * dds[:, None])
        y, yd, ydd = np.hstack(ys), np.hstack(yds), np.hstack(ydds)
        if self.extent == 1.0:
            return y, yd, ydd
        start = Reference(self.paths, self.law, self.horizon)(np.zeros(1))[0]
        return start + self.extent * (y - start), self.extent * yd, self.extent * ydd

    def with_horizon(self, horizon: Horizon) -> Reference:
        """The same paths, law and extent over ``horizon``."""
        return Reference(self.paths, self.law, horizon, self.extent)

    def with_extent(self, extent: float) -> Reference:
        """The same reference with ``extent`` of the paths' travel (see the class)."""
        return Reference(self.paths, self.law, self.horizon, extent)
