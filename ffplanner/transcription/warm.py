"""Warm starts: a previous plan as the first iterate of a new solve.

A re-solve of the same task with a moved path, changed parameters or a shifted horizon
starts from the previous plan instead of the rigid guess (which is most of the setup:
a damped inverse kinematics per node): the plan is interpolated onto the new grid
(:func:`ffplanner.analysis.refine.interpolate_plan`: ``q``, ``v`` by cubic Hermite,
the rest linearly) and the SQP takes it from there. docs/performance.md has the
figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffplanner.analysis.refine import interpolate_plan
from ffplanner.analysis.zero_dynamics import HorizonAdvice
from ffplanner.errors import ConfigError

#: the per-node arrays of a start, as :meth:`NodeLayout.split` names them
ARRAYS = ("q", "v", "qdd", "a", "lam", "u", "ggl")


@dataclass(frozen=True)
class WarmStart:
    """A plan to start a solve from.

    Attributes:
        t: the plan's node times [s], increasing, shape (K,).
        arrays: per-node arrays ``q (K, nq)``, ``v, qdd, a (K, nv)``, ``lam (K, m)``,
            ``u (K, nu)`` and optionally ``nu (K, ny)`` (the GGL multipliers; zero when
            missing).
        time_shift: the new problem's time ``t`` starts from the plan at ``t + time_shift``
            [s] (a receding horizon); times past the plan's ends hold its end values.
        advice: the zero-dynamics advice of the plan's horizon (recomputed when ``None``).
        source: where the plan came from (for error messages).
    """

    t: np.ndarray
    arrays: dict[str, np.ndarray]
    time_shift: float = 0.0
    advice: HorizonAdvice | None = field(default=None, compare=False)
    source: str = "warm_start"

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) > 0):
            raise ConfigError(f"{len(t)} node times, not increasing", field=self.source, expected="a plan")
        missing = [k for k in ARRAYS[:-1] if k not in self.arrays]
        if missing:
            raise ConfigError(f"missing {', '.join(missing)}", field=self.source, expected="a plan")
        for k, a in self.arrays.items():
            if np.ndim(a) != 2 or len(a) != len(t) or not np.all(np.isfinite(a)):
                raise ConfigError(
                    f"{k} has shape {np.shape(a)} for {len(t)} nodes, or non-finite values",
                    field=self.source,
                    expected="finite per-node arrays",
                )
        if not np.isfinite(self.time_shift):
            raise ConfigError(f"got {self.time_shift!r}", field="time_shift", expected="a finite number [s]")

    @classmethod
    def from_result(cls, result, time_shift: float = 0.0, source: str = "warm_start") -> WarmStart:
        """The start from a :class:`~ffplanner.run.result.Result` (of ``plan`` or
        ``Result.load``)."""
        arrays = {k: np.asarray(getattr(result, k), dtype=float) for k in ARRAYS[:-1]}
        return cls(np.asarray(result.t, dtype=float), arrays, time_shift, source=source)

    @classmethod
    def from_iterate(cls, nlp, x: np.ndarray) -> WarmStart:
        """The start from an iterate ``x`` of ``nlp`` (the refinement's coarser plan)."""
        z = nlp.layout.split(x)
        return cls(np.asarray(nlp.t), {k: np.array(z[k]) for k in ARRAYS}, advice=nlp.horizon_advice)

    def same_span(self, t_new: np.ndarray) -> bool:
        """Whether the plan covers exactly ``[t_new[0], t_new[-1]]`` (no shift)."""
        tol = 1e-9 * max(1.0, float(abs(t_new[-1])))
        return (
            self.time_shift == 0.0 and abs(self.t[0] - t_new[0]) <= tol and abs(self.t[-1] - t_new[-1]) <= tol
        )

    def iterate(self, nlp) -> np.ndarray:
        """The plan on ``nlp``'s grid as its stored iterate.

        Raises:
            ConfigError: the plan's sizes do not fit the NLP (another system, formulation
                or number of closures), naming the array and both sizes.
        """
        L = nlp.layout
        want = {k: s for k, s in L.store_sizes.items() if k != "ggl"}
        for k, size in want.items():
            got = self.arrays[k].shape[1]
            if got != size:
                raise ConfigError(
                    f"the plan's {k} has {got} columns per node, this problem {size} "
                    "(another system or formulation)",
                    field=self.source,
                    expected="a plan of the same system and formulation",
                )
        arrays = dict(self.arrays)
        ggl = arrays.get("ggl")
        if ggl is None or ggl.shape[1] != L.nggl:
            arrays["ggl"] = np.zeros((len(self.t), L.nggl))
        t_new = np.clip(np.asarray(nlp.t) + self.time_shift, self.t[0], self.t[-1])
        out = interpolate_plan(nlp.system.model, L.euclidean, self.t, arrays, t_new)
        if not (len(t_new) == len(self.t) and np.allclose(t_new, self.t, rtol=0.0, atol=1e-12)):
            # the pseudo-accelerations lag q̈ by a fraction of the step (scheme.gammas), so
            # on another grid they are not the interpolated ones: where the fast modes are
            # excited the interpolated ones leave the recursion's rows 100× the residual
            # of recomputing them from the interpolated q̈ (docs/accuracy.md)
            out["a"] = nlp.options.scheme.pseudo_accelerations(out["qdd"], a0=out["a"][0])
        return L.join(**{k: out[k] for k in ARRAYS})
