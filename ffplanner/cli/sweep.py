"""``ffplanner sweep TASK --param NAME=V1,V2,... --out DIR``: a parameter study on Dask.

Every combination of the values is one Dask task (a LocalCluster of ``--workers``
single-threaded worker processes by default, or ``--scheduler ADDRESS``). The sweep
folder gets ``sweep.csv``, ``sweep.json``, ``sweep.png`` and one run folder per case.
A case that fails is a row with its status; the command fails (exit 2) only on bad
input or an unreachable scheduler.
"""

from __future__ import annotations

import logging
import math

from ffplanner.problem.parameters import parse_param
from ffplanner.progress import bar
from ffplanner.run.runfolder import check_target
from ffplanner.sweep import sweep, write_sweep


def register(sub) -> None:
    p = sub.add_parser("sweep", help="parameter study: solve a grid of cases on Dask")
    p.add_argument("task", help="task file (task.yaml)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a parameter and its values (repeat for a grid): nodes, rho_inf, "
        "max_iterations, control_regularization, formulation, stiffness.<joint>, "
        "damping.<joint>, rest.<joint>",
    )
    p.add_argument("--out", required=True, help="sweep folder to write")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument(
        "--threads", action="store_true", help="LocalCluster with threads instead of worker processes"
    )
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for --scheduler (default 5)")
    p.add_argument(
        "--replay",
        action="store_true",
        help="also replay each converged case (adds replay_max.<output> columns)",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write sweep.png")
    p.add_argument("--no-cases", action="store_true", help="do not write the per-case run folders")
    p.add_argument(
        "--quiet", action="store_true", help="no progress (no bar on a terminal, no line per case)"
    )
    p.set_defaults(func=run)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def run(args) -> int:
    if not getattr(args, "verbose", False):  # Dask logs its cluster life at INFO
        for name in (
            "distributed",
            "distributed.scheduler",
            "distributed.nanny",
            "distributed.core",
            "distributed.http.proxy",
            "distributed.worker",
        ):
            logging.getLogger(name).setLevel(logging.ERROR)
    params: dict[str, list] = {}
    for text in args.param:
        name, values = parse_param(text)
        if name in params:
            from ffplanner.errors import ConfigError

            raise ConfigError(
                f"parameter '{name}' given twice",
                field="--param",
                expected="each parameter once, with all its values",
            )
        params[name] = values
    names = list(params)
    check_target(args.out, "sweep")  # before any work: a bad --out touches nothing

    pbar = bar(math.prod(len(v) for v in params.values()), "sweep", unit="case", quiet=args.quiet)

    def progress(done, total, row):
        vals = ", ".join(f"{n}={_fmt(row[n])}" for n in names)
        if not args.quiet:
            pbar.write(
                f"[{done}/{total}] {row['case']} {vals}: {row['status']}, J = "
                f"{_fmt(row['objective'])}, {row['iterations']} it"
                + (f" ({row['error']})" if row.get("error") else "")
            )
        pbar.update(1, note=f"{row['case']} {row['status']}")

    with pbar:
        sw = sweep(
            args.task,
            params,
            scheduler=args.scheduler,
            workers=args.workers,
            processes=not args.threads,
            with_replay=args.replay,
            timeout=args.timeout,
            progress=progress,
        )
    out = write_sweep(args.out, sw, plot=not args.no_plot, case_folders=not args.no_cases)
    cols = ["case", *names, "status", "objective", "iterations", "solve_time_s", "max_abs_beta"]
    cols += [c for c in sw.columns() if c.startswith("replay_max.")]
    print("\n" + "  ".join(f"{c:>14s}" for c in cols))
    for r in sw.rows:
        print("  ".join(f"{_fmt(r.get(c, '')):>14s}" for c in cols))
    print(
        f"\n{len(sw.rows)} cases, {len(sw.failed)} failed, {sw.wall_time_s:.1f} s on "
        f"{sw.scheduler}; wrote {out}"
    )
    return 0
