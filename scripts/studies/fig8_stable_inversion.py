"""Paper Fig. 8: the planner against stable inversion on the serial machine.

    python scripts/studies/fig8_stable_inversion.py [--nodes 100,150,200]
        [--servo index3,stabilized] [--out runs/studies/fig8_stable_inversion]

Solves the stable-inversion BVP once (:mod:`ffplanner.analysis.stable_inversion`), plans the task
at each N with the paper's index-3 servo constraints and with the stabilized index-2
ones (``scheme.stabilized``), and prints the relative L2 differences of β(t) and of every control on the
planner's grid, and the relative difference of J. Writes ``fig8.json`` and
``fig8.png`` (phase diagram (β, β̇) of both, and T1(t)) into the output folder.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from pathlib import Path

import numpy as np

from ffplanner.analysis import stable_inversion as si
from ffplanner.planner import plan
from ffplanner.problem.task import load_task

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default=str(ROOT / "robots" / "serial_cart" / "task.yaml"))
    ap.add_argument("--nodes", default="100,150,200")
    ap.add_argument(
        "--servo",
        default="index3,stabilized",
        help="comma-separated: index3 (the paper's), stabilized (index-2, GGL)",
    )
    ap.add_argument("--out", default=str(ROOT / "runs" / "studies" / "fig8_stable_inversion"))
    args = ap.parse_args(argv)
    task = load_task(args.task).override(tol=0)
    inv = si.solve(task.problem)
    print(
        f"stable inversion: {inv.bvp_nodes} BVP nodes, {inv.solve_time_s:.1f} s; eigenvalues "
        f"at start {np.round(inv.eigenvalues_start.real, 3)}, at end "
        f"{np.round(inv.eigenvalues_end.real, 3)}"
    )
    rows, runs = [], []
    servos = [x.strip() for x in args.servo.split(",") if x.strip()]
    bad = [x for x in servos if x not in ("index3", "stabilized")]
    if bad:
        ap.error(f"--servo: unknown {bad}; expected index3 and/or stabilized")
    nodes = [int(x) for x in args.nodes.split(",")]
    for servo, n in itertools.product(servos, nodes):
        t = task.override(nodes=n, stabilized=servo == "stabilized")
        res = plan(t)
        s = inv.at(res.t)
        c = si.compare(res, s)
        rows.append({"nodes": n, "servo": servo, "converged": res.converged, **c})
        runs.append((f"{servo} N={n}", res, s))
        us = ", ".join(f"{k} {v * 100:.2f} %" for k, v in c["u"].items())
        print(
            f"{servo:10s} N = {n:4d}: beta {c['beta'] * 100:.3f} %, J {c['objective'] * 100:.3f} % "
            f"(planner {c['objective_planner']:.6f}, stable inversion "
            f"{c['objective_stable_inversion']:.6f}); controls {us}"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "task": args.task,
        "bvp_nodes": inv.bvp_nodes,
        "bvp_tol": inv.info["tol"],
        "eigenvalues_start": inv.eigenvalues_start.real.tolist(),
        "eigenvalues_end": inv.eigenvalues_end.real.tolist(),
        "rows": rows,
    }
    tmp = out / ".fig8.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    os.replace(tmp, out / "fig8.json")
    _plot(inv, runs, out / "fig8.png")
    print(f"wrote {out}")
    return 0


def _plot(inv, runs, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fine = inv.at(np.linspace(inv.t[0], inv.t[-1], 1001))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax1.plot(fine.beta[:, 0], fine.beta_dot[:, 0], "k-", lw=2, label="stable inversion")
    ax2.plot(fine.t, fine.u[:, 1], "k-", lw=2, label="stable inversion")
    for n, res, _ in runs:
        ax1.plot(res.beta[:, 0], res.beta_dot[:, 0], ".-", ms=3, lw=0.8, label=f"planner {n}")
        ax2.plot(res.t, res.u[:, 1], ".-", ms=3, lw=0.8, label=f"planner {n}")
    ax1.set_xlabel("β [rad]")
    ax1.set_ylabel("dβ/dt [rad/s]")
    ax1.set_title("phase diagram of the internal dynamics")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(f"{runs[0][1].actuator_names[1]} [N m]")
    ax2.set_title("control T1")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    from ffplanner.viz.plots import save_figure

    save_figure(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
