"""``ffplanner export RUN --rate HZ --format csv|ros2|npz|json --out PATH``: the plan at a
controller's rate (cubic Hermite q, v; piecewise linear u and accelerations; see
:mod:`ffplanner.run.export`)."""

from __future__ import annotations

from ffplanner.run.export import FORMATS, ExportOptions, export_run


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="resample a run at a controller's rate and write CSV, a "
        "ROS 2 bag (JointTrajectory), NPZ or JSON",
    )
    p.add_argument("run", help="run folder (with result.npz)")
    p.add_argument("--rate", type=float, required=True, help="sample rate [Hz], e.g. 1000")
    p.add_argument("--format", default="csv", choices=FORMATS, help="output format (csv)")
    p.add_argument("--out", required=True, help="file to write (a folder for ros2)")
    p.add_argument("--force", action="store_true", help="replace an existing output")
    p.add_argument("--task", help="task file the run was planned from (default: recorded)")
    p.add_argument("--system", help="system file, if no task is given")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args) -> int:
    opts = ExportOptions(rate=args.rate, format=args.format, force=args.force)
    table = export_run(args.run, opts, args.out, task=args.task, system_file=args.system)
    if not args.quiet:
        print(
            f"wrote {args.out}: {len(table.t)} samples at {opts.rate:g} Hz from 0 to "
            f"{table.t[-1]:.6g} s, {len(table.actuator_names)} actuators, "
            f"{len(table.v_names)} joints ({args.format})"
        )
    return 0
