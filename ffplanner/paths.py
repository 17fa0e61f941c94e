"""Prescribed output paths: geometric primitives, time laws and the reference ``y_d(t)``.

A :class:`Path` maps the path parameter ``s ∈ [0, 1]`` to a point; a :class:`TimeLaw`
maps the normalized motion time ``τ ∈ [0, 1]`` to ``s`` rest-to-rest; the
:class:`Reference` pads the motion with pre- and post-actuation phases in which the
output is held still, so ``y_d(t)`` is defined on the whole horizon ``[0, T]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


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
        raise ConfigError(f"unknown time law '{name}'",
                          expected="one of " + ", ".join(TIME_LAWS)) from None


# --------------------------------------------------------------------- paths
class Path:
    """Base class: a curve ``p(s)``, ``s ∈ [0, 1]``, of dimension ``dim``."""

    dim: int

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(p, dp/ds, d²p/ds²)``, each of shape (len(s), dim)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Line(Path):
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
class Arc(Path):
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
class Hold(Path):
    """A constant point (the output held still)."""

    point: tuple[float, ...]

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.point)

    def evaluate(self, s):
        n = len(np.atleast_1d(s))
        p = np.tile(np.asarray(self.point, dtype=float), (n, 1))
        return p, np.zeros_like(p), np.zeros_like(p)


PATH_TYPES: dict[str, type[Path]] = {"line": Line, "arc": Arc, "hold": Hold}


# ------------------------------------------------------------------- horizon
@dataclass(frozen=True)
class Horizon:
    """Pre-actuation, motion and post-actuation durations [s] and the node count.

    The grid is uniform: ``t_k = k h``, ``k = 0..N-1``, ``h = T/(N-1)``, ``T = pre +
    motion + post``.
    """

    pre: float
    motion: float
    post: float
    nodes: int

    def __post_init__(self) -> None:
        if self.nodes < 3:
            raise ConfigError(f"got {self.nodes} nodes", field="horizon.nodes",
                              expected="an integer >= 3")
        for name in ("pre", "post"):
            if getattr(self, name) < 0:
                raise ConfigError(f"got {getattr(self, name)}", field=f"horizon.{name}",
                                  expected="a duration >= 0 s")
        if self.motion <= 0:
            raise ConfigError(f"got {self.motion}", field="horizon.motion",
                              expected="a duration > 0 s")

    @property
    def duration(self) -> float:
        return self.pre + self.motion + self.post

    @property
    def step(self) -> float:
        return self.duration / (self.nodes - 1)

    @property
    def times(self) -> np.ndarray:
        return np.linspace(0.0, self.duration, self.nodes)


class Reference:
    """The desired outputs over the horizon.

    Args:
        paths: one path per output, in the order of the system's outputs.
        law: the time law of the motion phase.
        horizon: pre/motion/post durations.
    """

    def __init__(self, paths: list[Path], law: TimeLaw, horizon: Horizon) -> None:
        self.paths = list(paths)
        self.law = law
        self.horizon = horizon
        self.dim = sum(p.dim for p in self.paths)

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
            pv, dp, ddp = p.evaluate(s)
            ys.append(pv)
            yds.append(dp * ds[:, None])
            ydds.append(ddp * ds[:, None] ** 2 + dp * dds[:, None])
        return np.hstack(ys), np.hstack(yds), np.hstack(ydds)
