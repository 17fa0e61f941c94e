"""The accuracy report of a plan (``summary.json``'s ``accuracy`` block): plain typed
data, read and written by the run folder; :mod:`ffplanner.analysis.accuracy` computes it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffplanner.errors import ConfigError


@dataclass
class Level:
    """One solve of the refinement: its grid size, SQP outcome and estimated error."""

    nodes: int
    iterations: int
    status: str
    estimated_output_error: float  # the largest over outputs [m or rad]; nan unsolved
    solve_time_s: float


@dataclass
class AccuracyReport:
    """What a plan's accuracy is, and how the grid got there (``summary.json``'s
    ``accuracy`` block; ``error`` is kept in ``result.npz``).

    Attributes:
        tolerance: the target [each output's unit]; 0: the grid was given.
        output_target: per named output, what the refinement aimed at [m or rad]:
            ``tolerance``, for a short position path a fraction of its extent
            (:class:`~ffplanner.analysis.accuracy.AccuracyOptions`, ``relative``); empty
            when the grid was given.
        estimated_output_error: per named output [m or rad] (:class:`Estimate`).
        worst: per named output, the node and time [s] of its largest error.
        nodes_initial, nodes: the task's grid size and the final one.
        grid: ``"uniform"`` or ``"non-uniform"``.
        levels: every solve of the refinement.
        propagation, open_loop_rate_per_s, open_loop_amplification: see :class:`Estimate`.
        zigzag: every control's node-to-node oscillation ratio; oscillations: those
            above the limit (actuator, ratio, node, t).
        reason: why the plan is ``unresolved`` (or, with ``tolerance = 0``, what the
            user should know), else ``None``.
        error: the propagated output error per node and named output (N, n_outputs).
        min_step_s, max_step_s: the grid's smallest and largest step [s].
    """

    tolerance: float
    estimated_output_error: dict[str, float]
    worst: dict[str, dict]
    nodes_initial: int
    nodes: int
    grid: str
    levels: list[Level]
    propagation: str
    open_loop_rate_per_s: float
    open_loop_amplification: float
    zigzag: dict[str, float]
    oscillations: list[dict]
    reason: str | None
    error: np.ndarray
    min_step_s: float
    max_step_s: float
    zigzag_limit: float = 0.15
    output_target: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The JSON block (no arrays)."""
        out = {k: v for k, v in vars(self).items() if k not in ("error", "levels")}
        out["levels"] = [vars(lv) for lv in self.levels]
        return out

    @classmethod
    def from_dict(cls, d: dict, error: np.ndarray) -> AccuracyReport:
        """Inverse of :meth:`as_dict` (with the ``error`` array read separately).

        Raises:
            ConfigError: a block that is not an accuracy report.
        """
        try:
            levels = [Level(**lv) for lv in d["levels"]]
            # runs saved before per-output tolerances have none: the one tolerance held
            kw = {k: d[k] for k in cls.__dataclass_fields__ if k not in ("error", "levels", "output_target")}
            kw["output_target"] = dict(d.get("output_target", {}))
            return cls(**kw, levels=levels, error=np.asarray(error, dtype=float))
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"not an accuracy report ({exc})", field="accuracy") from None

    def lines(self) -> list[str]:
        """The CLI summary lines."""
        errs = ", ".join(f"{k} {v:.3g}" for k, v in self.estimated_output_error.items())
        tol = "given grid (--tol 0)" if self.tolerance == 0 else f"tolerance {self.tolerance:g}"
        tighter = {k: v for k, v in self.output_target.items() if v < self.tolerance}
        if tighter:
            tol += "; target " + ", ".join(f"{k} {v:.3g}" for k, v in tighter.items()) + " (short path)"
        out = [
            f"accuracy: estimated output error {errs} ({tol}; {self.propagation} "
            f"propagation); grid {self.grid}, N = {self.nodes_initial} -> {self.nodes}, "
            f"h = {self.min_step_s:.3g} ... {self.max_step_s:.3g} s"
        ]
        for o in self.oscillations:
            if self.reason and f"'{o['actuator']}' oscillates" in self.reason:
                continue  # the reason's line names it, with the same figures
            what = (
                f"zig-zag {o['ratio']:.2f} of max |u| (limit {self.zigzag_limit:.2f})"
                if o["ratio"] > self.zigzag_limit
                else f"a burst of {o.get('burst', 0.0):.3g} times the 95th percentile of |u|"
            )
            out.append(
                f"accuracy: control '{o['actuator']}' oscillates from node to node: {what}, "
                f"worst at node {o['node']}, t = {o['t']:.4f} s"
            )
        if self.reason:
            out.append(f"accuracy: {self.reason}")
        return out
