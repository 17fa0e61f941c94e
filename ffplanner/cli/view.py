"""``ffplanner view RUN_DIR``: meshcat playback of a run, live in the browser or as a page."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "view",
        help="play a run back in the browser (meshcat)",
        description="Serve the run's meshcat playback on a local web server until interrupted "
        "(Ctrl-C), or with --html write a self-contained page that needs no network.",
    )
    p.add_argument("run_dir", help="run folder written by 'ffplanner plan'")
    p.add_argument("--html", metavar="FILE", help="write a self-contained playback page instead of serving")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)"
    )
    p.add_argument("--port", type=int, help="TCP port (default: the first free one from 7000)")
    p.add_argument(
        "--allow-mesh-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="also embed mesh files from DIR (repeatable); by default only meshes "
        "in the robot's folder and example-robot-data's are shown, so a page "
        "never carries other files of this machine",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from ffplanner.viz.page import write_playback_html
    from ffplanner.viz.run_model import load_run
    from ffplanner.viz.server import PlaybackServer

    if args.html:  # before the work: never replace a file ffplanner did not write
        from ffplanner.run.runfolder import check_replaceable

        check_replaceable(Path(args.html), "--html")
    result = load_run(args.run_dir)
    if args.html:
        path = write_playback_html(Path(args.html), result, args.allow_mesh_dir)
        print(f"playback page: {path} (open it in a browser; add #t=SECONDS to pause at a time)")
        return 0
    if args.port is not None and not 0 < args.port < 65536:
        from ffplanner.errors import FFPlannerError

        raise FFPlannerError(f"--port {args.port}: expected a TCP port between 1 and 65535")
    server = PlaybackServer(result, host=args.host, port=args.port, mesh_dirs=args.allow_mesh_dir).start()
    stop = threading.Event()

    def _stop(signum, frame) -> None:
        stop.set()

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"serving the playback of {args.run_dir} at {server.url}", flush=True)
        print("press Ctrl-C to stop", flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        server.close()
        for s, h in previous.items():
            signal.signal(s, h)
    print("stopped", file=sys.stderr)
    return 0
