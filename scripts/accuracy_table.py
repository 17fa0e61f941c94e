#!/usr/bin/env python
"""The measured table of docs/accuracy.md: the project's robots and generated elastic
chains planned with default settings (tolerance 1e-4 in each output's unit, the relative
target of short position paths), once with non-uniform and once with uniform refinement;
one markdown row per task.

    python scripts/accuracy_table.py [NAME ...] [--rel-tol R]   (names below; default: all;
    --rel-tol 0: the tolerance alone)

The generated chains come from the tests' factory (``tests/chain_factory.py``): planar,
no gravity, joint 1 driven and the others spring-dampers, the tip's y on a line.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import ffplanner

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from chain_factory import Chain, write_chain  # noqa: E402

ROBOTS = {
    "serial": "serial_cart",
    "kinova": "kinova_elastic",
    "panda": "panda_elastic",
    "ur5": "ur5_elastic",
    "chain7": "chain7_elastic",
    "3rpr": "parallel_3rpr",
    "pendulum": "double_pendulum_elastic",
}
CHAINS = {
    "chain5": Chain(5, 40.0, 0.05),
    "chain5_fast": Chain(5, 100.0, 0.02, motion=0.6),
    "chain6": Chain(6, 25.0, 0.03, motion=1.2),
}


def _task(name: str, folder: Path, rel_tol: float | None) -> ffplanner.Task:
    if name in ROBOTS:
        task = ffplanner.load_task(ROOT / "robots" / ROBOTS[name] / "task.yaml")
    else:
        task = ffplanner.load_task(write_chain(folder / name, CHAINS[name]))
    return task.override(rel_tol=rel_tol)


def _row(name: str, folder: Path, rel_tol: float | None) -> str:
    task = _task(name, folder, rel_tol)
    runs = {}
    for mode in ("non-uniform", "uniform"):
        t0 = time.perf_counter()
        res = ffplanner.plan(replace(task, accuracy=replace(task.accuracy, refinement=mode)))
        runs[mode] = (res, time.perf_counter() - t0)
    res, wall = runs["non-uniform"]
    even, wall_even = runs["uniform"]
    levels = " → ".join(
        f"{lv.nodes}" + ("" if lv.status == "converged" else f" ({lv.status})") for lv in res.accuracy.levels
    )
    acc = res.accuracy
    est = ", ".join(
        f"{k} {v:.2g} ({acc.output_target.get(k, acc.tolerance):.2g})"
        for k, v in acc.estimated_output_error.items()
    )
    return (
        f"| {name} | {res.status.value}: {levels}; **{len(res.t)}** | {est} | "
        f"{even.status.value}: {len(even.t)} | {wall:.1f} s (uniform {wall_even:.1f} s) |"
    )


def main() -> None:
    names = [*ROBOTS, *CHAINS]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="of " + ", ".join(names) + " (default: all)")
    ap.add_argument("--rel-tol", type=float, help="accuracy.relative (default: the package's; 0: off)")
    args = ap.parse_args()
    unknown = [n for n in args.names if n not in names]
    if unknown:
        ap.error(f"unknown task {', '.join(unknown)}: expected one of {', '.join(names)}")
    args.names = args.names or names
    print(
        "| task | non-uniform: status, levels; nodes | final estimate (target) "
        "| uniform: status, nodes | time |"
    )
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            print(_row(name, Path(tmp), args.rel_tol), flush=True)


if __name__ == "__main__":
    main()
