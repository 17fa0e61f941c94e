"""``ffplanner plan TASK --out DIR``: solve a task and write its run folder."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np

from ffplanner.analysis.boundary import moving_end, moving_start
from ffplanner.analysis.zero_dynamics import unstable_end_rate
from ffplanner.errors import ConfigError
from ffplanner.planner import plan
from ffplanner.problem.task import load_task
from ffplanner.progress import bar
from ffplanner.run.result import Result, write_run
from ffplanner.run.run_info import SolverRecord
from ffplanner.transcription.warm import WarmStart

_log = logging.getLogger(__name__)

HEADER = (
    f"{'it':>3} {'objective J':>14} {'constraint':>10} {'stationarity':>12} {'step':>6} "
    f"{'QP it':>5} {'QP ms':>7}"
)


def register(sub) -> None:
    p = sub.add_parser("plan", help="solve a task and write its run folder")
    p.add_argument("task", help="task file (task.yaml)")
    p.add_argument("--out", help="run folder to write (required unless --classical or --robot list)")
    p.add_argument(
        "--nodes", type=int, help="override the number of time nodes N (the starting grid of the refinement)"
    )
    p.add_argument(
        "--tol",
        type=float,
        help="accuracy tolerance: the estimated output error "
        "allowed, in each output's unit (m, rad; default 1e-4, accuracy.tolerance "
        "in the task); 0 keeps the given grid",
    )
    p.add_argument(
        "--rel-tol",
        type=float,
        help="a position output's tolerance is at most this fraction of its path's extent, "
        "never below a twentieth of --tol (default 1e-4, accuracy.relative in the task; 0: off)",
    )
    p.add_argument("--rho-inf", type=float, help="override the generalized-alpha spectral radius")
    p.add_argument(
        "--stabilized",
        action="store_true",
        default=None,
        help="servo constraints at position and velocity level (stabilized index-2 "
        "generalized-alpha, scheme.stabilized: true)",
    )
    p.add_argument("--formulation", help="override the formulation (minimal | absolute)")
    p.add_argument(
        "--warm-start",
        metavar="RUN",
        help="start from the plan of a previous run folder (or its result.npz) instead of "
        "the rigid guess: the same task with a moved path, changed parameters or another "
        "grid; with refinement on and the same horizon, solved on that plan's grid first",
    )
    p.add_argument(
        "--warm-shift",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="with --warm-start: time t of this task starts from the previous plan at "
        "t + SECONDS (a receding horizon; default 0)",
    )
    p.add_argument(
        "--robot",
        help="use this example-robot-data robot (e.g. ur5, panda) with the "
        "task's system overlay instead of the URDF it names; "
        "'ffplanner plan - --robot list' lists the names",
    )
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--no-playback", action="store_true", help="do not write playback.html")
    p.add_argument("--quiet", action="store_true", help="no iteration table")
    p.add_argument(
        "--classical",
        action="store_true",
        help="instead of planning, integrate the servo constraints forward as an "
        "initial-value problem (the classical method; diverges on non-minimum-phase "
        "systems) and report; writes nothing",
    )
    p.set_defaults(func=run)


def format_iteration(rec) -> str:
    return (
        f"{rec.iteration:3d} {rec.objective:14.8e} {rec.constraint_violation:10.2e} "
        f"{rec.stationarity:12.2e} {rec.step_length:6.3f} {rec.qp_iterations:5d} "
        f"{rec.qp_time_s * 1e3:7.2f}"
    )


def run_extras(plots: bool, playback: bool):
    """The hook that adds plots and the playback page to a run folder being written."""

    def extras(folder: Path, result: Result) -> None:
        if plots:
            try:
                from ffplanner.viz.plots import write_plots
            except ImportError:
                _log.warning("plots skipped: ffplanner.viz.plots is not available")
            else:
                write_plots(folder, result)
        if playback:
            try:
                from ffplanner.viz.page import write_playback_html
            except ImportError:
                _log.warning("playback skipped: ffplanner.viz.page is not available")
            else:
                write_playback_html(folder / "playback.html", result)

    return extras


def run(args) -> int:
    if args.robot == "list":
        from ffplanner.model.robots import available

        print("\n".join(available()))
        return 0
    if not args.out and not args.classical:
        raise ConfigError("missing", field="--out", expected="the run folder to write")
    if not args.classical:  # refuse a bad --out before any work: nothing is touched
        from ffplanner.run.runfolder import run_targets

        out, diag = run_targets(args.out)
    system = _robot_system(args.task, args.robot) if args.robot else None
    task = load_task(args.task, system=system).override(
        nodes=args.nodes,
        rho_inf=args.rho_inf,
        formulation=args.formulation,
        stabilized=args.stabilized,
        tol=args.tol,
        rel_tol=args.rel_tol,
    )
    if args.classical:
        return _classical(task)
    warm = _warm_start(args.warm_start, args.warm_shift) if args.warm_start else None
    # a bar over the refinement levels on a terminal only; the table goes above it
    levels = bar(
        task.accuracy.max_levels if task.accuracy.tolerance > 0 else 1,
        "refinement",
        unit="level",
        quiet=args.quiet,
    )
    if not args.quiet:
        print(
            f"ffplanner plan {args.task}: N = {task.problem.reference.horizon.nodes}, "
            f"rho_inf = {task.transcription.scheme.rho_inf}, formulation = {task.formulation}"
            + (", stabilized servo constraints" if task.transcription.stabilized else "")
        )
        print(HEADER, flush=True)

    def progress(rec):
        if not args.quiet:
            levels.write(format_iteration(rec))

    def level(k, nodes, uniform):
        if k and not args.quiet:
            grid = "uniform" if uniform else "non-uniform"
            levels.write(f"refinement level {k}: N = {nodes} ({grid} grid)")
            levels.write(HEADER)
        levels.update(1, note=f"level {k}: N = {nodes}")

    with levels:
        result = plan(task, callback=progress, level_callback=level, warm_start=warm)
        levels.finish()
    s = result.summary()
    lines = [
        f"status: {s['status']} after {s['iterations']} iterations",
        f"objective J = {_num(s['objective'], '.8g')}",
        f"max servo error = {_num(s['max_servo_error'])} m, max dynamics residual = "
        f"{_num(s['max_dynamics_residual'])}, max constraint violation = "
        f"{_num(s['max_constraint_violation'])}, stationarity = {_num(s['stationarity'])}",
        f"setup {s['setup_time_s']:.3f} s, solve {s['solve_time_s']:.3f} s",
        _solver_line(result.info.solver),
    ]
    if result.info.continuation:
        # the coarser solves' iterations are in the table above, before this grid's
        steps = ", ".join(
            f"{c['nodes']} nodes ({c['status']}, {c['iterations']} it{'' if c['used'] else ', not used'})"
            for c in result.info.continuation
        )
        lines.append(f"start: sequenced from {steps} (the setup time includes them)")
    if result.accuracy is not None:
        lines += result.accuracy.lines()
    problem = task.problem
    gravity = problem.system.model.gravity.linear
    passive = np.asarray(problem.system.passive_v, dtype=int)
    notes = (
        moving_start(result, problem.rest, gravity),
        moving_end(result, problem.rest, passive, unstable_end_rate(result.info.zero_dynamics)),
    )
    lines += [f"note: {note}" for note in notes if note is not None]
    if not result.converged:
        write_run(result, diag)
        print("\n".join(lines), file=sys.stderr)
        what = "the plan is not accurate" if s["status"] == "unresolved" else "the SQP did not converge"
        print(
            f"ffplanner plan: error: {what} (status {s['status']}); "
            f"nothing written to {out}; diagnostics kept in {diag}",
            file=sys.stderr,
        )
        return 1
    write_run(result, out, extras=run_extras(not args.no_plots, not args.no_playback))
    print("\n".join(lines))
    print(f"run folder: {out}")
    return 0


def _warm_start(run: str, shift: float) -> WarmStart:
    """The start from a run folder (its ``result.npz``) or a ``result.npz`` itself."""
    path = Path(run)
    npz = path / "result.npz" if path.is_dir() else path
    if not npz.is_file():
        raise ConfigError(f"{run}: no result.npz there", field="--warm-start", expected="a run folder")
    return WarmStart.from_result(Result.load(npz), time_shift=shift, source="--warm-start")


def _solver_line(record: SolverRecord | None) -> str:
    """Which termination test ended the solve and which Hessian strategies ran."""
    if record is None:
        return "solver: no record"
    text = f"solver: {record.termination} termination, {record.hessian} Hessian"
    if record.hessian_switch_iteration is not None:
        text += f" (switched to the exact Hessian at iteration {record.hessian_switch_iteration})"
    if record.strategy != record.hessian:  # the damped or inertia-corrected strategy
        text += f", last step {record.strategy}"
    if record.soc_steps:
        text += f", {record.soc_steps} second-order corrections"
    return text


def _num(value, fmt: str = ".3e") -> str:
    """A summary figure; non-finite ones are ``None`` in the summary (JSON has no NaN)."""
    return "nan" if value is None else format(value, fmt)


def _robot_system(task_file: str, robot: str):
    """The task's system overlay applied to example-robot-data's ``robot``."""
    from ffplanner.config import Section, load_yaml
    from ffplanner.model.system import System

    tpath = Path(task_file)
    sys_file = (tpath.parent / Section(load_yaml(tpath), tpath).string("system")).resolve()
    data = dict(load_yaml(sys_file))
    data.pop("urdf", None)
    data["robot"] = robot
    return System.from_dict(data, sys_file)


def _classical(task) -> int:
    from ffplanner.analysis.servo_ivp import integrate_servo
    from ffplanner.planner import build
    from ffplanner.transcription.guess import rigid_guess

    nlp = build(task.problem, task.transcription)
    q0 = nlp.split(rigid_guess(nlp, task.problem.seed))["q"][0]
    r = integrate_servo(task.problem.system, task.problem.reference, q0, task.transcription.scheme)
    beta = np.abs(r.q[:, task.problem.system.passive_v]).max() if len(task.problem.system.passive_v) else 0.0
    if r.diverged:
        print(
            f"classical servo-constraint integration DIVERGED at t = {r.time:.4f} s of "
            f"{nlp.t[-1]:.4f} s: {r.reason}; max |passive| = {beta:.3g}, "
            f"max |u| = {np.abs(r.u).max():.3g}"
        )
    else:
        print(
            f"classical servo-constraint integration tracked the whole horizon: "
            f"max |passive| = {beta:.3g}, max |u| = {np.abs(r.u).max():.3g}"
        )
    return 0
