"""``ffplanner replay RUN_DIR``: replay the planned controls in an independent simulator.

``--engine pinocchio`` (default): Pinocchio's ABA + SciPy (:mod:`ffplanner.analysis.replay`),
``replay.json``; ``--engine mujoco``: MuJoCo compiles the same URDF
(:mod:`ffplanner.analysis.mujoco_replay`), ``replay_mujoco.json`` in the same structure.

Writes ``replay.json`` and ``replay.png`` into the run folder and prints the output
deviation (max and RMS per output) and whether the linearized open loop is unstable
(growth factor and rate). With ``--kp/--kd`` it also replays the same PD feedback with
and without the feed-forward; with ``--lqr`` the TV-LQR feedback on the full state
from the plan's own linearization, with and without the feed-forward.
"""

from __future__ import annotations

import numpy as np

from ffplanner.analysis.linearization import ClosedChainError
from ffplanner.analysis.replay import METHODS, ReplayOptions, replay, system_for_run, write_replay
from ffplanner.errors import ConfigError
from ffplanner.progress import bar


def _gains(text: str | None, flag: str) -> tuple[float, ...]:
    if text is None:
        return (0.0,)
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(
            f"got {text!r}", field=flag, expected="a number or comma-separated numbers, one per actuator"
        ) from None
    return vals


def register(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="replay the planned u(t) by forward simulation "
        "(Pinocchio ABA + SciPy) and report the output deviation",
    )
    p.add_argument("run", help="run folder (with result.npz)")
    p.add_argument(
        "--task",
        help="task file the run was planned from (default: recorded in the "
        "run, else system.yaml beside the URDF)",
    )
    p.add_argument("--system", help="system file, if no task is given")
    p.add_argument(
        "--method",
        default="auto",
        choices=METHODS,
        help="solve_ivp method (auto: DOP853, or Radau where the feedback makes the loop stiff)",
    )
    p.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance (1e-10)")
    p.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance (1e-10)")
    p.add_argument("--kp", help="PD stiffness on the actuated joints (one or per actuator)")
    p.add_argument("--kd", help="PD damping on the actuated joints (one or per actuator)")
    p.add_argument(
        "--lqr",
        action="store_true",
        help="also replay with time-varying LQR feedback on the full state (from the "
        "plan's linearization), with and without the feed-forward: on an "
        "unstable open loop the deviation then measures the feed-forward",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        help="output samples per grid interval (default 4 when the task is known, else 1 = the nodes)",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write replay.png")
    p.add_argument(
        "--engine",
        default="pinocchio",
        choices=("pinocchio", "mujoco"),
        help="simulator: pinocchio (ABA + SciPy, replay.json) or mujoco (MuJoCo "
        "compiles the URDF; replay_mujoco.json)",
    )
    p.add_argument(
        "--timestep", type=float, default=1e-4, help="MuJoCo's fine step [s] (1e-4; --engine mujoco)"
    )
    p.add_argument(
        "--integrator",
        default="RK4",
        choices=("RK4", "implicitfast"),
        help="MuJoCo's integrator (RK4; --engine mujoco)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    result, system, reference = system_for_run(args.run, task=args.task, system_file=args.system)
    if args.lqr and system.nlam:  # refuse before any replay runs
        raise ClosedChainError(system)
    samples = args.samples if args.samples is not None else (4 if reference is not None else 1)
    kp, kd = _gains(args.kp, "--kp"), _gains(args.kd, "--kd")
    if args.engine == "mujoco":
        return _run_mujoco(args, result, system, reference, samples, kp, kd)
    base = dict(method=args.method, rtol=args.rtol, atol=args.atol, samples_per_interval=samples)
    opts_fb = ReplayOptions(**base, kp=kp, kd=kd)
    todo = [("feedforward", ReplayOptions(**base), True)]
    if opts_fb.has_pd:
        todo += [
            ("feedforward+pd", opts_fb, False),
            ("pd_only", ReplayOptions(**base, kp=kp, kd=kd, feedforward=False), False),
        ]
    if args.lqr:
        todo += [
            ("feedforward+lqr", ReplayOptions(**base, lqr=True), False),
            ("lqr_only", ReplayOptions(**base, lqr=True, feedforward=False), False),
        ]
    replays = {}
    with bar(len(todo), "replay", unit="replay", quiet=args.quiet) as pbar:
        for name, opts, check in todo:
            replays[name] = replay(result, system, opts, reference=reference, check=check)
            pbar.update(1, note=name)
    written = write_replay(args.run, replays, plot=not args.no_plot)
    if not result.converged:
        print(f"warning: the run did not converge (status {result.status.value})")
    steps = np.diff(result.t)
    grid = (
        f"h = {steps[0]:.4g} s"
        if np.ptp(steps) <= 1e-9 * steps.max()
        else f"h = {steps.min():.4g} ... {steps.max():.4g} s"
    )
    print(
        f"replay of {args.run} ({len(result.t)} nodes, {grid}, "
        f"{_methods(replays)}, rtol {args.rtol:g}, u piecewise linear)"
    )
    print(_open_loop_line(replays["feedforward"].stats["open_loop"], args.lqr))
    for name, r in replays.items():
        print(f"  {name}:")
        for out, s in r.stats["outputs"].items():
            unit = "m" + s.get("unit", "m")  # mm or mrad
            print(
                f"    {out:12s} max {s['max'] * 1e3:10.4f} {unit:4s} rms {s['rms'] * 1e3:10.4f} "
                f"{unit:4s} (max at t = {s['t_max']:.3f} s)"
            )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _methods(replays: dict) -> str:
    """The integrators the replays ran with, e.g. ``DOP853; Radau for feedforward+pd``."""
    used = {name: r.stats["integrator"]["method"] for name, r in replays.items()}
    first = used["feedforward"]
    others: dict[str, list[str]] = {}
    for name, m in used.items():
        if m != first:
            others.setdefault(m, []).append(name)
    return "; ".join([first] + [f"{m} for {', '.join(names)} (stiff)" for m, names in others.items()])


def _open_loop_line(ol: dict, lqr: bool) -> str:
    if ol.get("unstable") is None:
        return f"open loop: not analysed ({ol.get('note', 'no linearization')})"
    peak = f"fastest frozen-time rate {ol['peak_rate_per_s']:.3g} 1/s at t = {ol['t_peak_s']:.3f} s"
    if ol["unstable"]:
        hint = "see the lqr replays" if lqr else "replay with --lqr to measure the feed-forward"
        return (
            f"open loop: UNSTABLE: the linearized open loop amplifies deviations "
            f"x{ol['growth_factor']:.3g} by t = {ol['t_s']:.3f} s (mean rate "
            f"{ol['rate_per_s']:.3g} 1/s; {peak}): the feed-forward replay measures the "
            f"instability; {hint}"
        )
    return (
        f"open loop: stable (deviations grow at most x{ol['growth_factor']:.3g}, "
        f"threshold x{ol['threshold']:.3g}; {peak})"
    )


def _run_mujoco(args, result, system, reference, samples, kp, kd) -> int:
    """``--engine mujoco``: the same replays (feed-forward, with and without PD) in MuJoCo."""
    import json
    from pathlib import Path

    from ffplanner.analysis.mujoco_replay import MujocoOptions, mujoco_replay
    from ffplanner.analysis.replay import check_consistency, minimal_view

    if args.lqr:
        raise ConfigError(
            "the TV-LQR replay is not available in MuJoCo",
            field="--lqr",
            expected="--engine pinocchio for --lqr, or --kp/--kd",
        )
    result, absolute = minimal_view(result, system)
    if not absolute:
        check_consistency(system, result)
    base = dict(timestep=args.timestep, integrator=args.integrator, samples_per_interval=samples)
    todo = [("feedforward", MujocoOptions(**base))]
    fb = MujocoOptions(**base, kp=kp, kd=kd)
    if fb.has_pd:
        todo += [("feedforward+pd", fb), ("pd_only", MujocoOptions(**base, kp=kp, kd=kd, feedforward=False))]
    intervals = len(result.t) - 1
    replays = {}
    with bar(intervals * len(todo), "mujoco replay", unit="interval", quiet=args.quiet) as pbar:
        for name, opts in todo:
            replays[name] = mujoco_replay(
                result, system, opts, reference=reference, progress=lambda k, n=name: pbar.update(1, note=n)
            )
    written = write_replay(args.run, replays, plot=not args.no_plot, name="replay_mujoco")
    own = Path(args.run) / "replay.json"
    own_doc = None
    if own.is_file():
        try:
            own_doc = json.loads(own.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            own_doc = None
    print(
        f"MuJoCo replay of {args.run} ({len(result.t)} nodes, {args.integrator}, fine step "
        f"<= {args.timestep:g} s, u piecewise linear)"
    )
    for name, r in replays.items():
        print(f"  {name}:")
        for out, s in r.stats["outputs"].items():
            unit = "m" + s.get("unit", "m")
            line = (
                f"    {out:12s} max {s['max'] * 1e3:10.4f} {unit:4s} rms {s['rms'] * 1e3:10.4f} "
                f"{unit:4s} (max at t = {s['t_max']:.3f} s)"
            )
            ref = (
                (own_doc or {}).get(name, {}).get("outputs", {}).get(out)
                if isinstance(own_doc, dict)
                else None
            )
            if isinstance(ref, dict) and isinstance(ref.get("max"), (int, float)) and ref["max"] > 0:
                line += f"; replay.json {ref['max'] * 1e3:.4f} {unit} (x{s['max'] / ref['max']:.3f})"
            print(line)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
