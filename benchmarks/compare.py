"""ffplanner and its peers side by side on the serial task, in one process.

Per grid size every solver is built once (code generation, ``nlpsol``: timed apart),
solved once right after (the single solve from scratch), then the repeats interleave
the solvers round-robin so that load from other processes hits every solver alike;
the tables give the medians of those repeats (a repeated solve).
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any

from benchmarks import peers
from benchmarks.common import Run, Sample, median_run

Progress = Callable[[str], None] | None


def compare_serial(
    nodes: int = 100,
    repeats: int = 5,
    solvers: tuple[str, ...] = ("ffplanner", "acados", "casadi_sx"),
    progress: Progress = None,
) -> list[Run]:
    """The serial task by each solver at ``nodes``; every name in ``solvers`` must be
    available (see :func:`benchmarks.peers.available`)."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    made = {name: peers.get(name)(nodes) for name in solvers}
    try:
        builds: dict[str, dict[str, float]] = {}
        firsts: dict[str, Sample] = {}
        for name, peer in made.items():
            gc.collect()
            builds[name] = peer.build()
            firsts[name] = peer.solve()
            if progress:
                progress(
                    f"serial N={nodes} {name} build {builds[name]['build_s']:.2f} s, "
                    f"first solve {firsts[name].solve_s:.4f} s"
                )
        samples: dict[str, list[Sample]] = {s: [] for s in solvers}
        for r in range(repeats):
            for name, peer in made.items():
                gc.collect()
                samples[name].append(peer.solve())
                if progress:
                    progress(
                        f"serial N={nodes} {name} repeat {r + 1}/{repeats}: "
                        f"solve {samples[name][-1].solve_s:.4f} s"
                    )
    finally:
        for peer in made.values():
            peer.close()
    return [median_run(s, nodes, samples[s], builds[s], firsts[s]) for s in solvers]


#: share of a from-scratch solve above which its ratio is labelled setup-dominated
SETUP_DOMINATED = 0.5


def ratios(runs: list[Run], ref: str = "ffplanner") -> dict[str, dict[str, Any]]:
    """``peer / ffplanner`` of the solver call (``solve``), of a repeated solve
    (``total`` = setup + solve) and of a single solve from scratch (``scratch`` = build
    + first solve); ``setup_dominated`` when build and setup are most of the peer's
    from-scratch time; the relative difference of J."""
    base = next(r for r in runs if r.solver == ref)
    out: dict[str, dict[str, Any]] = {}
    for r in runs:
        out[r.solver] = {
            "solve": r.solve_s / base.solve_s,
            "total": r.total_s / base.total_s,
            "scratch": r.scratch_s / base.scratch_s,
            "setup_dominated": bool(r.build_s + r.setup_s > SETUP_DOMINATED * r.scratch_s),
            "objective_rel_diff": abs(r.objective - base.objective) / abs(base.objective),
        }
    return out


def group(nodes: int, runs: list[Run]) -> dict[str, Any]:
    """The JSON record of one grid size."""
    return {"nodes": nodes, "runs": [r.as_dict() for r in runs], "ratios": ratios(runs)}
