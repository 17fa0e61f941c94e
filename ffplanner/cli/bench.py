"""``ffplanner bench [--smoke] [--out DIR]``: the scripted benchmarks, JSON + Markdown.

Runs the serial reference task by ffplanner and by the two peers side by side (CasADi
SX by hand + IPOPT; ffplanner's NLP + IPOPT), the horizon scaling N = 100 … 6400 and the
DOF scaling on the generated flexible link, and writes ``bench.json`` and ``bench.md``.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

from ffplanner.bench import BenchConfig, markdown, run_benchmarks
from ffplanner.errors import ConfigError
from ffplanner.progress import bar

_log = logging.getLogger(__name__)

SECTIONS = ("serial", "peers", "horizon", "dof")


def register(sub) -> None:
    p = sub.add_parser("bench", help="run the benchmarks (peers, horizon and DOF scaling)")
    p.add_argument(
        "--smoke",
        action="store_true",
        help="tiny configuration (N = 20, one repeat) that checks the benchmark works",
    )
    p.add_argument("--out", default="runs/bench", help="folder for bench.json and bench.md")
    p.add_argument(
        "--repeats", type=int, help="repeats per measurement, peers at large N included (median; default 5)"
    )
    p.add_argument(
        "--sections", default=",".join(SECTIONS), help="comma-separated subset of " + ", ".join(SECTIONS)
    )
    p.add_argument("--no-peers", action="store_true", help="ffplanner only (no CasADi/IPOPT)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = BenchConfig.smoke() if args.smoke else BenchConfig()
    if args.repeats is not None:
        if args.repeats < 1:
            raise ConfigError(f"got {args.repeats}", field="--repeats", expected="an integer >= 1")
        cfg.repeats = cfg.serial_repeats = cfg.dof_repeats = cfg.peer_repeats = args.repeats
    sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        raise ConfigError(
            f"unknown section(s) {bad}", field="--sections", expected="a subset of " + ", ".join(SECTIONS)
        )
    if args.no_peers:
        cfg.solvers = ("ffplanner",)
        sections = tuple(s for s in sections if s != "peers")

    pbar = bar(None, "bench", unit="step", quiet=args.quiet)

    def progress(msg: str) -> None:
        if not args.quiet:
            pbar.write(msg, file=sys.stderr)
        pbar.update(1, note=msg.split(":")[0])

    with pbar:
        rep = run_benchmarks(cfg, sections, progress=progress)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (
        ("bench.json", json.dumps(rep, indent=2, default=str) + "\n"),
        ("bench.md", markdown(rep) + "\n"),
    ):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out / name)
    print(markdown(rep))
    print(f"report: {out / 'bench.json'}, {out / 'bench.md'}")
    return 0
