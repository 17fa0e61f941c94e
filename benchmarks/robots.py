"""Solve times on the real-robot cases of the accuracy work (docs/accuracy.md): each task
planned with default settings (the grid refined until the estimated output error meets
the tolerance), then its final grid solved again from the cold rigid guess, repeated.

The first figure is what a user waits for; the second is the SQP on the refined,
non-uniform grid alone (the same task and grid, ``tol = 0``), comparable with the serial
task's per-iteration times.
"""

from __future__ import annotations

import gc
import statistics
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from benchmarks.common import ROOT
from benchmarks.scaling import Progress
from ffplanner.planner import plan
from ffplanner.problem.task import load_task

#: the robot folders this section can plan (name → task file); the default run takes the
#: accuracy work's arm and chain, the smoke run the small double pendulum
CASES = {
    name: ROOT / "robots" / name / "task.yaml"
    for name in ("kinova_elastic", "chain7_elastic", "double_pendulum_elastic")
}


def robot_case(name: str, path: Path, repeats: int = 3) -> dict[str, Any]:
    """The default plan of ``path`` (its levels and wall time) and ``repeats`` cold solves
    of its final grid (median solve time, iterations, time per iteration)."""
    task = load_task(path)
    t0 = time.perf_counter()
    res = plan(task)
    wall = time.perf_counter() - t0
    acc = res.accuracy
    levels = [] if acc is None else [vars(lv) for lv in acc.levels]
    fixed = replace(task, problem=task.problem.with_grid(res.t)).override(tol=0)
    solves, iters, per_it, converged = [], [], [], []
    for _ in range(repeats):
        gc.collect()
        r = plan(fixed)
        solves.append(r.timings["solve_time_s"])
        iters.append(r.iterations)
        per_it.append(r.timings["solve_time_s"] / max(1, r.iterations))
        converged.append(bool(r.converged))
    return {
        "name": name,
        "status": res.status.value,
        "nodes_initial": None if acc is None else acc.nodes_initial,
        "nodes": len(res.t),
        "grid": None if acc is None else acc.grid,
        "estimated_output_error": {} if acc is None else dict(acc.estimated_output_error),
        "levels": levels,
        "plan_wall_s": wall,
        "levels_solve_s": sum(lv["solve_time_s"] for lv in levels),
        "final_grid": {
            "solve_s": statistics.median(solves),
            "iterations": int(statistics.median(iters)),
            "per_iteration_s": statistics.median(per_it),
            "converged": all(converged),
            "samples_solve_s": solves,
        },
    }


def robot_solves(
    repeats: int = 3, progress: Progress = None, cases: tuple[tuple[str, Path], ...] = ()
) -> list[dict[str, Any]]:
    """:func:`robot_case` for every ``(name, task file)`` of ``cases``."""
    out = []
    for name, path in cases:
        row = robot_case(name, path, repeats)
        out.append(row)
        if progress:
            fg = row["final_grid"]
            progress(
                f"robots {name}: {row['status']}, {row['nodes_initial']} -> {row['nodes']} nodes in "
                f"{row['plan_wall_s']:.1f} s; final grid solve {fg['solve_s'] * 1e3:.0f} ms, "
                f"{fg['iterations']} it"
            )
    return out
