"""``ffplanner plot RUN_DIR [RUN_DIR ...]``: redo the plots of runs, overlaid when several."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "plot",
        help="redo the PNG plots of a run (overlay several runs)",
        description="Write servo_errors.png, joints.png, phase.png and controls.png. One run: "
        "into its folder (or --out). Several runs: overlaid, into --out (default: "
        "the first run's folder).",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run folders written by 'ffplanner plan'")
    p.add_argument("--out", metavar="DIR", help="folder for the PNG files")
    p.add_argument(
        "--labels", nargs="+", metavar="LABEL", help="legend labels, one per run (default: the folder names)"
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from ffplanner.errors import FFPlannerError
    from ffplanner.run.runfolder import check_replaceable, check_target, io_error, write_marker
    from ffplanner.viz.plots import FIGURES, plot_runs
    from ffplanner.viz.run_model import load_run

    results = [load_run(d) for d in args.run_dirs]
    labels = args.labels or [Path(d).resolve().name for d in args.run_dirs]
    if len(labels) != len(results):
        raise FFPlannerError(
            f"--labels: got {len(labels)} labels for {len(results)} runs (expected one label per RUN_DIR)"
        )
    out = Path(args.out) if args.out else Path(args.run_dirs[0])
    if args.out and not out.exists():  # a folder plot creates is its own: marked
        check_target(out, kind="plots")
        try:
            out.mkdir(parents=True)
            write_marker(out, "plots")
        except OSError as exc:
            raise io_error(exc, out, "create") from None
    for name in FIGURES:  # refuse before any PNG is written, not halfway through
        check_replaceable(out / f"{name}.png")
    paths = plot_runs(out, results, labels if len(results) > 1 else None)
    for p in paths:
        print(p)
    return 0
