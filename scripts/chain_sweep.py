#!/usr/bin/env python
"""Random planar elastic chains of the flexible-manipulator class, planned with default
settings and replayed with PD (kp 100, kd 20) and with PD alone: one JSON line per chain.
The tables of docs/accuracy.md ("Eight chains drawn at random", "Six softer") come from

    python3 scripts/chain_sweep.py OUT --seed 11 --count 8
    python3 scripts/chain_sweep.py OUT --seed 12 --count 6 --stiffness 5,20 --damping 0.005,0.02 --decimals 4

Per chain, drawn in this order: 6–9 links (joint 1 driven, the others spring-dampers;
``tests/chain_factory.py``), the stiffness c [N m/rad] and damping d [N m s/rad]
log-uniform in their ranges (c rounded to 0.1, d to ``--decimals`` decimals), a tip line
of 0.1–0.3 m along y (0.01 m) in 0.8–1.5 s (0.1 s), 0.5 s pre- and post-actuation.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import ffplanner
from ffplanner.analysis.replay import ReplayOptions, replay

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from chain_factory import Chain, write_chain  # noqa: E402
from factories import midpoint_zigzag  # noqa: E402


def _range(text: str) -> tuple[float, float]:
    lo, hi = (float(v) for v in text.split(","))
    if not 0 < lo <= hi:
        raise argparse.ArgumentTypeError(f"expected LOW,HIGH with 0 < LOW <= HIGH, got {text!r}")
    return lo, hi


def draw(rng: np.random.Generator, stiffness, damping, decimals: int) -> Chain:
    """One chain of the class (the draws in the order of the module's docstring)."""
    links = int(rng.integers(6, 10))
    c = float(np.round(np.exp(rng.uniform(np.log(stiffness[0]), np.log(stiffness[1]))), 1))
    d = float(np.round(np.exp(rng.uniform(np.log(damping[0]), np.log(damping[1]))), decimals))
    line = float(np.round(rng.uniform(0.1, 0.3), 2))
    motion = float(np.round(rng.uniform(0.8, 1.5), 1))
    return Chain(links, c, d, line=line, motion=motion)


def run(ch: Chain, folder: Path) -> dict:
    """Plan ``ch`` with default settings and replay it; the table row."""
    task = ffplanner.load_task(write_chain(folder, ch))
    row: dict = dict(links=ch.links, c=ch.stiffness, d=ch.damping, line=ch.line, motion=ch.motion)
    t0 = time.perf_counter()
    r = ffplanner.plan(task)
    row.update(
        status=r.status.value,
        time=round(time.perf_counter() - t0, 1),
        nodes=len(r.t),
        zigzag=round(float(midpoint_zigzag(r.u).max()), 3),
        estimate=r.accuracy.estimated_output_error if r.accuracy else None,
        levels=[(lv.nodes, lv.status) for lv in r.accuracy.levels] if r.accuracy else None,
    )
    if not r.converged:
        # a failed plan does not reproduce the model's dynamics: replay refuses it
        row.update(ff_pd=None, pd_alone=None)
        return row
    system, ref = task.problem.system, task.problem.with_grid(r.t).reference
    opts = dict(kp=100.0, kd=20.0, samples_per_interval=4)
    ff = replay(r, system, ReplayOptions(**opts), reference=ref)
    pd = replay(r, system, ReplayOptions(**opts, feedforward=False), reference=ref, check=False)
    row.update(
        ff_pd={o: float(ff.max_deviation(o)) for o in system.output_names},
        pd_alone={o: float(pd.max_deviation(o)) for o in system.output_names},
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="folder for the chains' files")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--stiffness", type=_range, default=(10.0, 100.0), help="LOW,HIGH [N m/rad]")
    ap.add_argument("--damping", type=_range, default=(0.01, 0.1), help="LOW,HIGH [N m s/rad]")
    ap.add_argument("--decimals", type=int, default=3, help="decimals d is rounded to")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    for _ in range(a.count):
        ch = draw(rng, a.stiffness, a.damping, a.decimals)
        print(json.dumps(run(ch, a.out / f"{ch.name}_l{ch.line:g}_m{ch.motion:g}")), flush=True)


if __name__ == "__main__":
    main()
