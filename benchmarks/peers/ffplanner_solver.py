"""ffplanner itself: :func:`ffplanner.plan` on the task's own grid (``tol = 0``)."""

from __future__ import annotations

import time
from pathlib import Path

from benchmarks.common import SERIAL_TASK, Sample
from benchmarks.peers import Peer
from ffplanner.planner import plan
from ffplanner.problem.task import Task, load_task


def plan_sample(task: Task) -> Sample:
    """One :func:`~ffplanner.plan` of ``task``: setup = transcription + rigid guess.
    ``plan_wall_s`` is the whole call, which also estimates the plan's output error."""
    t0 = time.perf_counter()
    res = plan(task)
    wall = time.perf_counter() - t0
    return Sample(
        res.objective,
        res.iterations,
        bool(res.converged),
        res.timings["setup_time_s"],
        res.timings["solve_time_s"],
        {
            "qp_s": res.timings["qp_time_s"],
            "eval_s": res.timings["eval_time_s"],
            "max_servo_error": res.residuals["max_servo_error"],
            "max_abs_u": [float(x) for x in res.info.max_abs_u],
            "plan_wall_s": wall,
        },
    )


class FFPlanner(Peer):
    """ffplanner: transcription with fixed sparsity patterns, rigid guess, SQP. It has
    no reusable build: every :func:`~ffplanner.plan` transcribes anew (its setup)."""

    name = "ffplanner"
    label = "ffplanner (SQP, basis QP)"

    def __init__(self, nodes: int, task_path: Path = SERIAL_TASK) -> None:
        super().__init__(nodes)
        self.task_path = task_path
        self.task: Task | None = None

    def build(self) -> dict[str, float]:
        t0 = time.perf_counter()
        self.task = load_task(self.task_path).override(nodes=self.nodes, tol=0)
        return {"build_s": time.perf_counter() - t0}

    def solve(self) -> Sample:
        if self.task is None:
            raise RuntimeError("build() first")
        return plan_sample(self.task)
