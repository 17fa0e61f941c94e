#!/usr/bin/env python3
"""Profile one ffplanner solve of the serial task (cProfile; pyinstrument is not
installed here): where the time goes, by function, and the SQP's own split.

    python3 -m benchmarks.profile_ffplanner [--nodes 100] [--repeats 10] [--top 25]
"""

import argparse
import cProfile
import io
import pstats

from benchmarks.common import SERIAL_TASK
from ffplanner.planner import plan
from ffplanner.problem.task import load_task

ap = argparse.ArgumentParser()
ap.add_argument("--nodes", type=int, default=100)
ap.add_argument("--repeats", type=int, default=10)
ap.add_argument("--top", type=int, default=25)
ap.add_argument("--task", default=str(SERIAL_TASK))
a = ap.parse_args()
task = load_task(a.task).override(tol=0, nodes=a.nodes)
plan(task)  # warm-up
prof = cProfile.Profile()
split = {"setup": 0.0, "solve": 0.0, "qp": 0.0, "eval": 0.0}
prof.enable()
for _ in range(a.repeats):
    r = plan(task)
    split["setup"] += r.timings["setup_time_s"]
    split["solve"] += r.timings["solve_time_s"]
    split["qp"] += r.timings["qp_time_s"]
    split["eval"] += r.timings["eval_time_s"]
prof.disable()
print(
    f"N = {a.nodes}, {r.iterations} iterations; per solve (ms, profiled, so slower): "
    + ", ".join(f"{k} {v / a.repeats * 1e3:.1f}" for k, v in split.items())
)
for key in ("tottime", "cumulative"):
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats(key).print_stats(a.top)
    print(s.getvalue())
