#!/usr/bin/env python
"""Warm against cold re-solves of the serial task on its given grid (``--tol 0``): the
same task, the tip's path moved by 1 cm, the passive spring 10 % stiffer. Cold and warm
solves interleaved, medians of the repeats, one line per case. Figures in
docs/warm-start.md.

    python scripts/bench_warm_start.py [--nodes 100,400,1600] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import ffplanner
from ffplanner.problem.parameters import apply_parameters

ROOT = Path(__file__).resolve().parents[1] / "robots" / "serial_cart"


def moved(nodes: int, dy: float, folder: Path) -> ffplanner.Task:
    """The serial task with the tip's arc moved by ``dy`` [m]."""
    text = (ROOT / "task.yaml").read_text(encoding="utf-8")
    text = text.replace("system: system.yaml", f"system: {ROOT / 'system.yaml'}")
    text = text.replace("center: [0.0, -1.5]", f"center: [0.0, {-1.5 + dy}]")
    path = folder / f"moved_{nodes}.yaml"
    path.write_text(text, encoding="utf-8")
    return ffplanner.load_task(path).override(tol=0, nodes=nodes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nodes", default="100,400,1600")
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    print(
        "N | case | cold: it, setup + solve [ms] | warm: it, setup + solve [ms] | warm / cold"
        " | plan() wall cold, warm [ms]"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in a.nodes.split(",")):
            base = ffplanner.load_task(ROOT / "task.yaml").override(tol=0, nodes=n)
            prev = ffplanner.plan(base)
            cases = {
                "same task": base,
                "path moved 1 cm": moved(n, 0.01, Path(tmp)),
                "stiffness 50 -> 55 N m/rad": apply_parameters(base, {"stiffness.joint3": 55.0}),
            }
            for name, task in cases.items():
                runs: dict[str, list[tuple[float, int, float, float]]] = {"cold": [], "warm": []}
                for _ in range(a.repeats):
                    for mode in ("cold", "warm"):
                        w0 = time.perf_counter()
                        r = ffplanner.plan(task, warm_start=prev if mode == "warm" else None)
                        wall = time.perf_counter() - w0
                        cost = r.timings["setup_time_s"] + r.timings["solve_time_s"]
                        runs[mode].append((cost, r.iterations, r.objective, wall))
                med = {m: [statistics.median(x[i] for x in v) for i in range(4)] for m, v in runs.items()}
                c, w = med["cold"], med["warm"]
                assert abs(w[2] - c[2]) <= 1e-8 * abs(c[2]), (w[2], c[2])
                print(
                    f"{n} | {name} | {c[1]:.0f}, {c[0] * 1e3:.1f} | {w[1]:.0f}, {w[0] * 1e3:.1f} | "
                    f"{w[0] / c[0]:.2f} | {c[3] * 1e3:.0f}, {w[3] * 1e3:.0f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
