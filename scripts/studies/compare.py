"""Compare the cases of a sweep folder with a reference: the finest grid, one case, or
stable inversion (solved per distinct system of the sweep).

    python scripts/studies/compare.py SWEEP_DIR --against finest|stable-inversion|case_NNN
        [--control joint1]

For every converged case: relative L2 differences (over the case's nodes) of the
passive coordinate(s) and of every control, the relative difference of J, and the
max |Δ control| in the pre-/post-actuation phases. Writes
``compare_<against>.csv`` and ``compare_<against>.png`` (the chosen control of every
case over the reference, and the differences) into the sweep folder and prints the
table. The finest-grid reference is sampled with ``Result.sample`` (u linear, q cubic
Hermite between its nodes).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

from ffplanner.analysis import stable_inversion as si
from ffplanner.problem.parameters import apply_parameters
from ffplanner.problem.task import load_task
from ffplanner.run.result import Result


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _reference_for(against: str, sweep_dir: Path, doc: dict, rows: list[dict], results: dict[str, Result]):
    """A function ``case_row, result -> (beta_ref, u_ref, J_ref)`` on the case's grid."""
    if against == "stable-inversion":
        task = load_task(doc["task"]).override(tol=0)
        cache: dict[tuple, si.StableInversion] = {}

        def ref(row, res):
            over = dict(res.info.overrides or {})
            passive = {k: v for k, v in over.items() if "." in k}
            key = tuple(sorted(passive.items()))
            if key not in cache:
                t = apply_parameters(task, passive) if passive else task
                cache[key] = si.solve(t.problem, tol=1e-5)
            s = cache[key].at(res.t)
            return s.beta, s.u, s.objective

        return ref
    if against == "finest":
        name = max(results, key=lambda c: len(results[c].t))
    else:
        name = against
        if name not in results:
            sys.exit(
                f"compare.py: no converged case '{name}' in {sweep_dir} (cases: {', '.join(sorted(results))})"
            )
    best = results[name]

    def ref(row, res):
        smp = best.sample(res.t)
        beta = smp["q"][:, best.passive_index]
        h = np.diff(res.t)
        return beta, smp["u"], float(np.sum(h[:, None] * beta[:-1] ** 2))

    return ref


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--against", default="finest", help="finest, stable-inversion or a case name (case_003)")
    ap.add_argument("--control", default=None, help="control to plot (default: the second)")
    args = ap.parse_args(argv)
    sweep_dir = Path(args.sweep_dir)
    doc = json.loads((sweep_dir / "sweep.json").read_text())
    rows = doc["rows"]
    names = list(doc["params"])
    results = {
        r["case"]: Result.load(sweep_dir / "cases" / r["case"] / "result.npz")
        for r in rows
        if r["converged"] and (sweep_dir / "cases" / r["case"]).is_dir()
    }
    if not results:
        sys.exit(f"compare.py: no converged case with a run folder in {sweep_dir}")
    ref = _reference_for(args.against, sweep_dir, doc, rows, results)
    first = next(iter(results.values()))
    actuators = first.actuator_names
    control = args.control or actuators[min(1, len(actuators) - 1)]
    ci = actuators.index(control)
    table, curves = [], []
    for row in rows:
        res = results.get(row["case"])
        if res is None:
            continue
        beta_ref, u_ref, J_ref = ref(row, res)
        pre, post = res.info.pre, res.info.post
        outside = (res.t < pre) | (res.t > res.t[-1] - post)
        rec = {
            "case": row["case"],
            **{n: row[n] for n in names},
            "rel_l2_beta": _rel(res.beta, beta_ref),
            **{f"rel_l2_u.{a}": _rel(res.u[:, i], u_ref[:, i]) for i, a in enumerate(actuators)},
            "rel_J": abs(res.objective - J_ref) / abs(J_ref),
            f"max_abs_du_pre_post.{control}": float(np.abs(res.u[outside, ci] - u_ref[outside, ci]).max()),
            "objective": res.objective,
            "objective_ref": J_ref,
        }
        table.append(rec)
        curves.append((row, res, u_ref[:, ci]))
    tag = args.against.replace("-", "_")
    cols = list(table[0])
    tmp = sweep_dir / f".compare_{tag}.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(table)
    os.replace(tmp, sweep_dir / f"compare_{tag}.csv")
    _plot(curves, names, control, args.against, sweep_dir / f"compare_{tag}.png")
    print(f"against {args.against}:")
    print("  ".join(f"{c:>16s}" for c in cols))
    for rec in table:
        print("  ".join(f"{v:>16.5g}" if isinstance(v, float) else f"{v!s:>16s}" for v in rec.values()))
    return 0


def _plot(curves, names, control, against, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for row, res, uref in curves:
        lab = ", ".join(
            f"{n}={row[n]:g}" if isinstance(row[n], (int, float)) else f"{n}={row[n]}" for n in names
        )
        ax1.plot(res.t, res.u[:, res.actuator_names.index(control)], lw=1.1, label=lab)
        ax2.plot(res.t, res.u[:, res.actuator_names.index(control)] - uref, lw=1.1, label=lab)
    ax1.set_ylabel(f"{control} [N or N m]")
    ax2.set_ylabel(f"{control} - reference")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2)
    fig.suptitle(f"{control}: cases against {against}")
    fig.tight_layout()
    from ffplanner.viz.plots import save_figure

    save_figure(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
