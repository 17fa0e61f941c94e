"""Run the benchmarks from a checkout and write ``bench.json`` + ``bench.md``.

    python3 -m benchmarks [--out runs/bench] [--sections peers,horizon,dof,robots]
                          [--solvers ffplanner,acados,casadi_sx,ipopt_ffnlp]
                          [--nodes 100,400,1600] [--repeats R] [--smoke] [--quiet]
    python3 -m benchmarks table runs/bench/bench.json      # the tables again
    python3 -m benchmarks docs runs/bench/bench.json       # docs/performance.md + README

(``python3 benchmarks/run.py ...`` is the same.) Peers whose packages are missing are
skipped with the reason and the install command; ``--solvers`` naming one makes that
an error instead.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: make the checkout importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import peers
from benchmarks.common import machine, versions
from benchmarks.compare import compare_serial, group
from benchmarks.report import markdown
from benchmarks.robots import CASES as ROBOT_CASES
from benchmarks.robots import robot_solves
from benchmarks.scaling import dof_scaling, horizon_scaling, serial_sample

SECTIONS = ("peers", "horizon", "dof", "robots")


@dataclass(frozen=True)
class BenchConfig:
    """What a benchmark run measures; ``peer_repeats[i]`` repeats at ``peer_nodes[i]``."""

    solvers: tuple[str, ...] = peers.NAMES
    peer_nodes: tuple[int, ...] = (100, 400, 1600)
    # N = 100 is cheap: more repeats steady the median on a shared machine
    peer_repeats: tuple[int, ...] = (9, 5, 5)
    horizon_nodes: tuple[int, ...] = (100, 200, 400, 800, 1600, 3200, 6400)
    horizon_repeats: int = 5
    fit_from: int = 400
    dof_segments: tuple[int, ...] = (2, 4, 8, 16, 32)
    dof_nodes: int = 100
    dof_repeats: int = 5
    #: the real-robot cases (names in :data:`benchmarks.robots.CASES`) and their repeats
    robot_cases: tuple[str, ...] = ("kinova_elastic", "chain7_elastic")
    robot_repeats: int = 3
    explicit_solvers: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.peer_repeats) != len(self.peer_nodes):
            raise ValueError("peer_repeats needs one count per entry of peer_nodes")
        counts = (*self.peer_repeats, self.horizon_repeats, self.dof_repeats, self.robot_repeats)
        if min(counts, default=1) < 1:
            raise ValueError("every repeat count must be >= 1")
        if min((*self.peer_nodes, *self.horizon_nodes, self.dof_nodes), default=3) < 3:
            raise ValueError("every grid needs >= 3 nodes")
        for s in self.solvers:
            peers.get(s)  # unknown names fail here, before anything runs
        unknown = set(self.robot_cases) - set(ROBOT_CASES)
        if unknown:
            raise ValueError(f"unknown robot cases {sorted(unknown)}; choose from {sorted(ROBOT_CASES)}")

    @classmethod
    def smoke(cls) -> BenchConfig:
        """A tiny configuration that keeps the benchmark working (the tests). N = 100 is
        the smallest grid on which every peer converges from the cold rigid guess."""
        return cls(
            peer_nodes=(100,),
            peer_repeats=(1,),
            horizon_nodes=(20, 40),
            horizon_repeats=1,
            fit_from=20,
            dof_segments=(2, 3),
            dof_nodes=20,
            dof_repeats=1,
            robot_cases=("double_pendulum_elastic",),
            robot_repeats=1,
        )

    def with_repeats(self, n: int) -> BenchConfig:
        return replace(
            self,
            peer_repeats=(n,) * len(self.peer_nodes),
            horizon_repeats=n,
            dof_repeats=n,
            robot_repeats=n,
        )


def run_benchmarks(
    cfg: BenchConfig, sections: tuple[str, ...] = SECTIONS, progress: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Run the configured benchmarks; the JSON-ready report."""
    t0 = time.perf_counter()
    rep: dict[str, Any] = {
        "config": asdict(cfg),
        "versions": versions(),
        "machine": machine(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    # the process's first plan loads the URDF, Pinocchio's data and caches: not a solve's cost
    serial_sample(100)
    if "peers" in sections:
        solvers, skipped = peers.available(cfg.solvers)
        if skipped and cfg.explicit_solvers:
            raise SystemExit("\n".join(f"{n}: {why}" for n, why in skipped.items()))
        for name, why in skipped.items():
            print(f"benchmarks: skipping {name}: {why}", file=sys.stderr)
        if "ffplanner" not in solvers:
            raise SystemExit("the peers are compared with ffplanner: keep 'ffplanner' in --solvers")
        rep["skipped"] = skipped
        rep["peers"] = [
            group(N, compare_serial(N, R, solvers, progress=progress))
            for N, R in zip(cfg.peer_nodes, cfg.peer_repeats, strict=True)
        ]
    if "horizon" in sections:
        rep["horizon"] = horizon_scaling(cfg.horizon_nodes, cfg.horizon_repeats, cfg.fit_from, progress)
    if "dof" in sections:
        rep["dof"] = dof_scaling(cfg.dof_segments, cfg.dof_nodes, cfg.dof_repeats, progress)
    if "robots" in sections:
        cases = tuple((name, ROBOT_CASES[name]) for name in cfg.robot_cases)
        rep["robots"] = robot_solves(cfg.robot_repeats, progress, cases)
    rep["wall_time_s"] = time.perf_counter() - t0
    rep["machine"]["load_average_end"] = list(os.getloadavg())
    return rep


def write_report(rep: dict[str, Any], out: Path) -> None:
    """``bench.json`` and ``bench.md`` in ``out``, each written whole or not at all."""
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (
        ("bench.json", json.dumps(rep, indent=2, default=str) + "\n"),
        ("bench.md", markdown(rep) + "\n"),
    ):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out / name)


def _ints(text: str, what: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: comma-separated integers, got {text!r}") from None


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python3 -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/bench", help="folder for bench.json and bench.md")
    ap.add_argument("--sections", default=",".join(SECTIONS), help="subset of " + ", ".join(SECTIONS))
    ap.add_argument("--solvers", help="subset of " + ", ".join(peers.NAMES) + " (default: all available)")
    ap.add_argument("--nodes", type=lambda s: _ints(s, "--nodes"), help="grid sizes of the peers section")
    ap.add_argument(
        "--repeats", type=int, help="repeats per measurement (median; default 9 at N=100, else 5)"
    )
    ap.add_argument("--smoke", action="store_true", help="tiny configuration that checks everything runs")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] in (["table"], ["docs"]):
        from benchmarks import docs_writer

        if argv[0] == "table":
            if len(argv) != 2:
                raise SystemExit("usage: python3 -m benchmarks table REPORT.json")
            if not Path(argv[1]).is_file():
                raise SystemExit(f"{argv[1]}: no such report (write one with python3 -m benchmarks)")
            print(markdown(json.loads(Path(argv[1]).read_text())))
            return 0
        return docs_writer.main(argv[1:])
    args = _parser().parse_args(argv)
    cfg = BenchConfig.smoke() if args.smoke else BenchConfig()
    if args.solvers:
        cfg = replace(cfg, solvers=tuple(s.strip() for s in args.solvers.split(",")), explicit_solvers=True)
    if args.nodes:
        default = cfg.peer_repeats[-1]
        cfg = replace(cfg, peer_nodes=args.nodes, peer_repeats=(default,) * len(args.nodes))
    if args.repeats is not None:
        cfg = cfg.with_repeats(args.repeats)
    sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        raise SystemExit(f"--sections: unknown {bad}; choose from {', '.join(SECTIONS)}")

    # the plans' own warnings (a control zig-zagging on a coarse study grid) say nothing
    # about speed; the report records each plan's status
    logging.getLogger("ffplanner").setLevel(logging.ERROR)

    def progress(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    rep = run_benchmarks(cfg, sections, progress)
    out = Path(args.out)
    write_report(rep, out)
    print(markdown(rep))
    print(f"report: {out / 'bench.json'}, {out / 'bench.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
