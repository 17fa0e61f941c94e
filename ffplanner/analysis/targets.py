"""The relative targets of short position paths: refinement past the tolerance while it
pays.

A plan within ``accuracy.tolerance`` is accurate; on a short path of a light arm it can
still be no better than what a stiff PD loop achieves alone (docs/accuracy.md, "Small
motions"), so the refinement aims lower there (``accuracy.relative``,
:meth:`~ffplanner.analysis.accuracy.AccuracyOptions.resolved`). That pursuit stops, and
the best plan within the tolerance is kept as ``converged`` with a note, when a level no
longer lowers the estimate (an estimate with a floor: the redundant Panda's end node,
2.9e-5 m from 248 to 2785 nodes) or when it has taken long against the time the
tolerance took.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ffplanner.analysis.accuracy import AccuracyOptions, Estimate

# a level must bring the worst error-to-target ratio below this fraction of the best one
# so far, or the pursuit stops
GAIN = 0.7
# the pursuit may take this multiple of the time until the tolerance was first met, and
# at least TIME_MIN [s]
TIME_FACTOR = 3.0
TIME_MIN = 2.0


@dataclass
class TargetPursuit:
    """The levels that met the tolerance but not the targets, and the best of them.

    Attributes:
        best: the plan (a :class:`~ffplanner.run.result.Result`) and its estimate with the
            smallest ratio to the targets.
        best_excess: that ratio (above 1: the targets missed).
        met_at: the refinement's elapsed time [s] when the tolerance was first met.
    """

    best: tuple[Any, Estimate] | None = None
    best_excess: float = float("inf")
    met_at: float | None = None

    def record(self, acc: AccuracyOptions, result, est: Estimate, elapsed: float) -> str | None:
        """Record a level within the tolerance; why the pursuit stops here, or ``None``."""
        excess = acc.excess(est.estimated_output_error)
        if self.met_at is None:
            self.met_at = elapsed
        before = self.best_excess
        if excess < before:
            self.best, self.best_excess = (result, est), excess
        if excess > GAIN * before:
            return (
                f"the estimate stopped falling ({excess:.3g} times the target, against "
                f"{before:.3g} on a coarser level)"
            )
        if elapsed > max(TIME_FACTOR * self.met_at, self.met_at + TIME_MIN):
            return f"{elapsed:.1f} s spent, against {self.met_at:.1f} s to meet the tolerance"
        return None

    def note(self, acc: AccuracyOptions, why: str) -> str:
        """What the kept plan misses, and why the refinement stopped short of it."""
        assert self.best is not None
        errors = self.best[1].estimated_output_error
        out = max(errors, key=lambda k: errors[k] / acc.target(k))
        return (
            f"the plan meets the tolerance {acc.tolerance:g}; the target of '{out}' for its "
            f"short path ({acc.target(out):.3g}, accuracy.relative = {acc.relative:g} of its "
            f"extent) was not reached: estimate {errors[out]:.3g}; refinement stopped: {why}"
        )


__all__ = ["TargetPursuit"]
