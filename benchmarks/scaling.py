"""Scaling studies of ffplanner: the horizon (serial task, same T, growing N) and the
degrees of freedom (the generated flexible link, ``n`` segments = ``n + 1`` DOF)."""

from __future__ import annotations

import gc
import resource
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.common import SERIAL_TASK, Sample, fit_exponent, median_run, peak_memory
from benchmarks.peers.ffplanner_solver import plan_sample
from ffplanner.problem.task import load_task

Progress = Callable[[str], None] | None

#: the smallest flexible link of the DOF target's fit (n = 4 … 32 segments)
TARGET_FROM_SEGMENTS = 4


def serial_sample(nodes: int, task_path: Path = SERIAL_TASK) -> Sample:
    """One ffplanner solve of the serial task at ``nodes`` (fresh transcription)."""
    return plan_sample(load_task(task_path).override(nodes=nodes, tol=0))


def horizon_scaling(
    nodes: tuple[int, ...] = (100, 200, 400, 800, 1600, 3200, 6400),
    repeats: int = 5,
    fit_from: int = 400,
    progress: Progress = None,
) -> dict[str, Any]:
    """ffplanner on the serial task for growing N: time per SQP iteration and total,
    setup, peak memory; the fitted exponents over ``N >= fit_from``."""
    # repeats interleaved over N (round-robin), so a burst of load from other processes
    # spreads over all N instead of bending the fitted exponent
    samples: dict[int, list[Sample]] = {N: [] for N in nodes}
    for _ in range(repeats):
        for N in nodes:
            gc.collect()
            samples[N].append(serial_sample(N))
    rows = []
    for N in nodes:
        run = median_run("ffplanner", N, samples[N])
        mem, _ = peak_memory(serial_sample, N)
        rows.append(
            {
                **run.as_dict(),
                "peak_memory_mb": mem,
                "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            }
        )
        if progress:
            progress(
                f"horizon N={N}: {run.iterations} it, solve {run.solve_s:.3f} s, "
                f"{run.per_iteration_s * 1e3:.2f} ms/it, peak {mem:.1f} MB"
            )
    fit = [r for r in rows if r["nodes"] >= fit_from]
    xs = [r["nodes"] for r in fit]
    return {
        "rows": rows,
        "fit_from": fit_from,
        "exponent_per_iteration": fit_exponent(xs, [r["per_iteration_s"] for r in fit]),
        "exponent_solve": fit_exponent(xs, [r["solve_s"] for r in fit]),
        "exponent_total": fit_exponent(xs, [r["total_s"] for r in fit]),
        "exponent_memory": fit_exponent(xs, [r["peak_memory_mb"] for r in fit]),
    }


def flexible_sample(segments: int, nodes: int = 100) -> Sample:
    """One ffplanner solve of the generated ``segments``-segment flexible link."""
    from ffplanner.model.flexible import write_flexible_link

    with tempfile.TemporaryDirectory() as tmp:
        task = load_task(write_flexible_link(Path(tmp), segments, nodes=nodes)).override(tol=0)
        sample = plan_sample(task)
    sample.extra["dof"] = segments + 1
    return sample


def dof_scaling(
    segments: tuple[int, ...] = (2, 4, 8, 16, 32),
    nodes: int = 100,
    repeats: int = 5,
    progress: Progress = None,
) -> dict[str, Any]:
    """Flexible link with ``n`` segments (``n + 1`` DOF) at fixed N: time per iteration."""
    samples: dict[int, list[Sample]] = {n: [] for n in segments}
    for _ in range(repeats):  # interleaved, as in horizon_scaling
        for n in segments:
            gc.collect()
            samples[n].append(flexible_sample(n, nodes))
    rows = []
    for n in segments:
        run = median_run("ffplanner", nodes, samples[n])
        rows.append({**run.as_dict(), "segments": n, "dof": n + 1})
        if progress:
            progress(
                f"dof n={n}: {run.iterations} it, solve {run.solve_s:.3f} s, "
                f"{run.per_iteration_s * 1e3:.2f} ms/it"
            )
    xs = [r["dof"] for r in rows]
    # the target's range starts at n = 4: below, fixed per-call costs flatten the curve
    fit = [r for r in rows if r["segments"] >= TARGET_FROM_SEGMENTS]
    return {
        "rows": rows,
        "nodes": nodes,
        "exponent_per_iteration": fit_exponent(xs, [r["per_iteration_s"] for r in rows]),
        "target_from_segments": TARGET_FROM_SEGMENTS,
        "exponent_per_iteration_target": (
            fit_exponent([r["dof"] for r in fit], [r["per_iteration_s"] for r in fit])
            if len(fit) >= 2
            else float("nan")
        ),
    }
