"""Warm starts: a re-solve from a previous plan reaches the cold solve's plan (the same
J to tolerance) in fewer SQP iterations, for the same task, a moved path, a changed
parameter, another grid and a shifted horizon; a plan that does not fit is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from factories import SERIAL_DIR, serial_task

import ffplanner
from ffplanner.analysis.refine import interpolate_plan
from ffplanner.cli import main
from ffplanner.errors import ConfigError
from ffplanner.problem.parameters import apply_parameters
from ffplanner.run.result import Result
from ffplanner.transcription.warm import WarmStart

N = 60


@pytest.fixture(scope="module")
def cold() -> ffplanner.Result:
    res = ffplanner.plan(serial_task(nodes=N))
    assert res.converged and res.iterations >= 3
    return res


def _same_plan(a: ffplanner.Result, b: ffplanner.Result) -> None:
    assert a.converged and b.converged
    assert a.objective == pytest.approx(b.objective, rel=1e-8)
    scale = np.abs(b.u).max()
    assert np.abs(a.u - b.u).max() <= 1e-5 * scale


def _moved_task(tmp_path: Path, center_y: float) -> ffplanner.Task:
    text = (SERIAL_DIR / "task.yaml").read_text(encoding="utf-8")
    text = text.replace("system: system.yaml", f"system: {SERIAL_DIR / 'system.yaml'}")
    text = text.replace("center: [0.0, -1.5]", f"center: [0.0, {center_y}]")
    path = tmp_path / "moved.yaml"
    path.write_text(text, encoding="utf-8")
    return ffplanner.load_task(path).override(tol=0, nodes=N)


def test_the_same_task_warm_takes_one_iteration(cold):
    warm = ffplanner.plan(serial_task(nodes=N), warm_start=cold)
    _same_plan(warm, cold)
    assert warm.iterations == 1 < cold.iterations


def test_a_moved_path(cold, tmp_path):
    task = _moved_task(tmp_path, -1.49)
    ref = ffplanner.plan(task)
    warm = ffplanner.plan(task, warm_start=cold)
    _same_plan(warm, ref)
    assert warm.iterations < ref.iterations
    # the first step trades the path's violation [m] for a smaller relative one in the
    # dynamics rows [N m]: the row-weighted merit takes it without a correction
    assert warm.info.solver is not None
    assert warm.info.solver.soc_trials == 0 and warm.info.solver.soc_steps == 0


def test_a_changed_parameter(cold):
    task = apply_parameters(serial_task(nodes=N), {"stiffness.joint3": 55.0})
    ref = ffplanner.plan(task)
    warm = ffplanner.plan(task, warm_start=cold)
    _same_plan(warm, ref)
    assert warm.iterations < ref.iterations


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_another_grid_and_a_shifted_horizon(cold):
    finer = serial_task(nodes=2 * N)
    ref = ffplanner.plan(finer)
    warm = ffplanner.plan(finer, warm_start=cold)  # interpolated onto the finer grid
    _same_plan(warm, ref)
    assert warm.iterations < ref.iterations
    # a receding horizon: this task's t starts from the plan at t + 0.05 s (ends held)
    shifted = ffplanner.plan(serial_task(nodes=N), warm_start=WarmStart.from_result(cold, time_shift=0.05))
    _same_plan(shifted, cold)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_with_refinement_the_plan_grid_is_reused():
    task = ffplanner.load_task(SERIAL_DIR / "task.yaml").override(nodes=N)
    task = task.override(tol=2e-3)
    ref = ffplanner.plan(task)
    assert ref.converged and ref.accuracy is not None and len(ref.accuracy.levels) > 1
    warm = ffplanner.plan(task, warm_start=ref)
    _same_plan(warm, ref)
    assert len(warm.t) == len(ref.t) and len(warm.accuracy.levels) == 1
    assert warm.iterations < ref.iterations


def test_on_another_grid_the_pseudo_accelerations_follow_the_recursion(cold):
    """Interpolated onto a grid that is not a refinement of the plan's, the start's
    pseudo-accelerations are the recursion's for the interpolated q̈: its rows start far
    closer to zero than with a interpolated like the other arrays."""
    task = serial_task(nodes=97)
    nlp = ffplanner.build(task.problem, task.transcription)
    x = WarmStart.from_result(cold).iterate(nlp)
    ga = nlp.row["ga"]
    recomputed = np.abs(nlp.constraints(x)[ga]).max()
    arrays = {k: np.asarray(getattr(cold, k)) for k in ("q", "v", "qdd", "a", "lam", "u")}
    arrays["ggl"] = np.zeros((len(cold.t), nlp.layout.nggl))
    z = nlp.split(x)
    z["a"] = interpolate_plan(nlp.system.model, nlp.layout.euclidean, cold.t, arrays, np.asarray(nlp.t))["a"]
    interpolated = np.abs(nlp.constraints(nlp.layout.join(**z))[ga]).max()
    assert recomputed < 0.1 * interpolated


def test_a_plan_that_does_not_fit_is_refused(cold):
    other = serial_task(nodes=N, formulation="absolute")
    with pytest.raises(ConfigError, match="warm_start"):
        ffplanner.plan(other, warm_start=cold)
    with pytest.raises(ConfigError, match="warm_start"):
        WarmStart(cold.t, {"q": cold.q})  # arrays missing
    bad = {k: getattr(cold, k) for k in ("q", "v", "qdd", "a", "lam", "u")}
    bad["u"] = bad["u"][:-1]
    with pytest.raises(ConfigError, match="warm_start"):
        WarmStart(cold.t, bad)


def test_cli_warm_start(cold, tmp_path):
    run = tmp_path / "cold"
    ffplanner.write_run(cold, run)
    out = tmp_path / "warm"
    args = ["plan", str(SERIAL_DIR / "task.yaml"), "--tol", "0", "--nodes", str(N), "--quiet"]
    assert main([*args, "--out", str(out), "--warm-start", str(run), "--no-plots", "--no-playback"]) == 0
    warm = Result.load(out / "result.npz")
    _same_plan(warm, cold)
    assert warm.iterations == 1
    assert main([*args, "--out", str(tmp_path / "x"), "--warm-start", str(tmp_path / "none")]) == 2
