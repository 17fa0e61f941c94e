"""The accuracy estimate, grid refinement and the statuses they decide."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from factories import ROOT, SERIAL_TASK, midpoint_zigzag, serial_task

import ffplanner
from ffplanner.analysis import accuracy
from ffplanner.analysis.accuracy import AccuracyOptions, defects, estimate, oscillations
from ffplanner.analysis.defects import MAX_SUBSTEPS, UNRESOLVED_STEP
from ffplanner.analysis.linearization import linearize, mode_rates
from ffplanner.analysis.refine import grid_from_steps, refined_grid
from ffplanner.analysis.refine_reasons import given_grid_note
from ffplanner.analysis.replay import ReplayOptions, replay
from ffplanner.cli import main
from ffplanner.errors import ConfigError
from ffplanner.model.flexible import write_flexible_link
from ffplanner.solvers import sqp
from ffplanner.solvers.sqp import Status


@pytest.fixture(scope="module")
def serial60():
    return ffplanner.plan(serial_task(nodes=60))


def test_estimate_is_honest_on_the_serial_reference(serial60):
    """Stable open loop: the propagated estimate against the feed-forward replay, per
    output (the bar is a factor 3; measured within 1 %)."""
    r = serial60
    system = serial_task().problem.system
    est = estimate(system, r.t, r.q, r.v, r.u)
    rep = replay(r, system, ReplayOptions())
    assert est.propagation == "open-loop"
    for name, val in est.estimated_output_error.items():
        measured = rep.stats["outputs"][name]["max"]
        assert measured / 3 <= val <= 3 * measured, (name, val, measured)


def test_defects_are_third_order():
    """The local defect of a second-order scheme: halving h divides it by about 8."""
    system = serial_task().problem.system
    worst = []
    for n in (51, 101):
        r = ffplanner.plan(serial_task(nodes=n))
        worst.append(np.abs(defects(system, r.t, r.q, r.v, r.u)[:, : system.nv]).max())
    assert 5.0 < worst[0] / worst[1] < 11.0, worst


def test_a_diverging_defect_check_makes_the_estimate_infinite(serial60, monkeypatch):
    """Where the RK4 check overflows (modes it cannot resolve), the estimate is inf, not
    nan (a nan compares as under any tolerance, and ``max`` drops it), and says where."""
    r = serial60
    system = serial_task().problem.system
    v = r.v.copy()
    v[30] = 1e300  # the interval from node 30 overflows
    d = defects(system, r.t, r.q, v, r.u)
    assert np.isinf(d[30]).all() and np.isfinite(np.delete(d, 30, axis=0)).all()
    # the estimate of the plan itself, with that interval's check diverging
    monkeypatch.setattr(accuracy, "defects", lambda s, t, q, v_, u, *rest: defects(s, t, q, v, u, *rest))
    est = estimate(system, r.t, r.q, r.v, r.u)
    assert est.unbounded == [30]
    assert all(val == np.inf for val in est.estimated_output_error.values())
    assert all(node == est.unbounded[0] + 1 for node, _ in est.worst.values())
    note = given_grid_note(est, np.inf, 0.15)
    assert note is not None and f"first from node {est.unbounded[0]}" in note


def test_an_interval_far_too_long_for_its_fastest_mode_is_unbounded_without_integration(tmp_path):
    """The 8-segment flexible link's fastest mode is 3.2e4 1/s: on steps of 0.08 and
    0.1 s RK4 overflows even with 256 sub-steps, and the rates say so before any
    integration; the steps of 0.01 s are integrated as before, to the same bits."""
    task = ffplanner.load_task(write_flexible_link(tmp_path, 8, nodes=5))
    system = task.problem.system
    t = np.array([0.0, 0.01, 0.02, 0.1, 0.2])
    rng = np.random.default_rng(5)
    q = system.q_rest + 1e-3 * rng.standard_normal((len(t), system.nq))
    v = np.zeros((len(t), system.nv))
    u = np.zeros((len(t), system.nu))
    lin = linearize(system, q, v, u, t)
    rates = mode_rates(lin, UNRESOLVED_STEP * MAX_SUBSTEPS / np.diff(t))
    assert (np.diff(t) * rates >= UNRESOLVED_STEP * MAX_SUBSTEPS).tolist() == [False, False, True, True]
    assert rates[2] == pytest.approx(np.abs(np.linalg.eigvals(lin.A[2:4])).max(), rel=1e-12)
    full = defects(system, t, q, v, u)  # every interval integrated
    quick = defects(system, t, q, v, u, rates)
    assert np.isinf(full[2:]).all() and np.isinf(quick[2:]).all()
    assert np.isfinite(full[:2]).all()
    np.testing.assert_array_equal(quick[:2], full[:2])
    # an overflowed linearization is unbounded too, without an eigenvalue error
    A = lin.A.copy()
    A[3, 0, 0] = np.inf
    over = mode_rates(replace(lin, A=A), UNRESOLVED_STEP * MAX_SUBSTEPS / np.diff(t))
    assert np.isinf(over[2:]).all() and np.array_equal(over[:2], rates[:2])


def test_every_plan_reports_its_accuracy(serial60):
    acc = serial60.accuracy
    assert acc is not None and acc.tolerance == 0 and acc.grid == "uniform"
    assert acc.nodes == acc.nodes_initial == 60
    assert set(acc.estimated_output_error) == {"cart", "tip"}
    assert acc.error.shape == (60, 2)
    assert serial60.summary()["accuracy"]["estimated_output_error"]["tip"] > 0


def test_refinement_meets_the_tolerance():
    """From N = 40, tolerance 1 mm: refined until the estimate is under it; the replay of
    the refined plan agrees with the estimate (factor 3)."""
    task = serial_task(nodes=40, tol=1e-3)
    r = ffplanner.plan(task)
    acc = r.accuracy
    assert r.status is Status.CONVERGED
    assert acc.nodes > 40 and len(acc.levels) >= 2
    assert max(acc.estimated_output_error.values()) <= 1e-3
    rep = replay(r, task.problem.system, ReplayOptions())
    assert rep.stats["outputs"]["tip"]["max"] <= 3e-3
    assert np.all(np.diff(r.t) > 0) and r.t[-1] == pytest.approx(2.0)


def test_capped_refinement_is_unresolved(tmp_path):
    """A tolerance that the node cap cannot reach: status unresolved, exit 1, the run
    folder not written and the diagnostics kept."""
    task = replace(serial_task(nodes=40, tol=1e-6), accuracy=AccuracyOptions(tolerance=1e-6, max_nodes=120))
    r = ffplanner.plan(task)
    assert r.status is Status.UNRESOLVED and not r.converged
    assert "max_nodes" in r.accuracy.reason
    out = tmp_path / "run"
    task_file = tmp_path / "task.yaml"
    text = SERIAL_TASK.read_text()
    task_file.write_text(
        text.replace("system: system.yaml", f"system: {SERIAL_TASK.parent / 'system.yaml'}")
        + "accuracy: {tolerance: 1.0e-6, max_nodes: 120}\n"
    )
    code = main(
        ["plan", str(task_file), "--nodes", "40", "--out", str(out), "--quiet", "--no-plots", "--no-playback"]
    )
    assert code == 1 and not out.exists()
    summary = (tmp_path / "run.failed" / "summary.json").read_text()
    assert '"unresolved"' in summary


def test_a_failed_refined_level_returns_the_coarser_plan_unresolved(monkeypatch):
    """The SQP of every level after the first is cut to one iteration (a refined level that
    stalls): the result is the first level's converged plan, marked unresolved, with a
    reason that names the failed level, and the failed solve in the levels."""
    real = sqp.solve
    calls = []

    def second_fails(nlp, x0, options=None, callback=None):
        calls.append(nlp.N)
        if len(calls) > 1:
            options = replace(options or sqp.SQPOptions(), max_iterations=1)
        return real(nlp, x0, options, callback=callback)

    monkeypatch.setattr(sqp, "solve", second_fails)
    r = ffplanner.plan(serial_task(nodes=60, tol=1e-4))
    assert len(calls) >= 2 and calls[-1] > calls[0] == 60
    assert r.status is Status.UNRESOLVED and not r.converged
    assert len(r.t) == 60 and r.residuals["max_dynamics_residual"] < 1e-6
    acc = r.accuracy
    assert [lv.status for lv in acc.levels] == ["converged"] + ["max_iterations"] * (len(calls) - 1)
    assert max(acc.estimated_output_error.values()) > 1e-4
    assert f"refined level of {calls[-1]} nodes stopped (max_iterations" in acc.reason


def test_tol_zero_keeps_the_grid_and_reports_oscillation():
    """A given grid too coarse for the fast modes: the status stays the SQP's, the
    oscillation is reported with its figures."""
    t = np.linspace(0, 1, 41)
    u = np.where(np.arange(41) % 2, 1.0, -1.0)[:, None] * np.ones((1, 2))
    u[:, 1] = np.sin(2 * np.pi * t)
    ratios, osc = oscillations(t, u, ["a", "b"], 0.15)
    assert [o.actuator for o in osc] == ["a"] and ratios["a"] > 1.0 and ratios["b"] < 0.05


def test_refined_grid_is_graded_and_fine_where_the_defects_are():
    t = np.linspace(0.0, 2.0, 101)
    ind = np.full(100, 1e-8)
    ind[10:15] = 5e-5  # large defects early on (within what one level can do)
    contrib = ind[:, None, None] * np.ones((1, 3, 1))  # one output, three targets
    new = refined_grid(t, contrib, [slice(0, 1)], 1e-4)
    h = np.diff(new)
    assert new[0] == 0.0 and new[-1] == 2.0 and np.all(h > 0)
    assert np.max(h[1:] / h[:-1]) <= 1.2 + 1e-6 and np.max(h[:-1] / h[1:]) <= 1.2 + 1e-6
    k_fine = np.searchsorted(new, 0.25)
    k_coarse = np.searchsorted(new, 1.5)
    assert h[k_fine] < 0.7 * h[k_coarse]
    steps = grid_from_steps(t, np.full(100, 0.02))
    assert np.allclose(steps, t)  # nothing to refine: the same grid


def test_non_uniform_plan_round_trips(tmp_path):
    task = serial_task(nodes=40)
    T = task.problem.reference.horizon.duration
    s = np.linspace(0.0, 1.0, 40)
    r = ffplanner.plan(replace(task, problem=task.problem.with_grid(T * (s + 0.1 * np.sin(2 * np.pi * s)))))
    assert r.accuracy.grid == "non-uniform" and r.accuracy.nodes == 40
    path = tmp_path / "r.npz"
    r.save(path)
    back = ffplanner.Result.load(path)
    assert np.array_equal(back.t, r.t)
    assert back.accuracy.estimated_output_error == r.accuracy.estimated_output_error
    assert np.array_equal(back.accuracy.error, r.accuracy.error)
    s = back.sample(0.5 * (r.t[3] + r.t[4]))
    assert np.all(np.isfinite(s["u"]))


@pytest.mark.slow
def test_the_targets_are_reported_and_kept_through_the_run_folder(tmp_path, capsys):
    """The elastic double pendulum's tip on a 5 cm path: the command line reports the
    target (5e-6 m) beside the tolerance, summary.json and result.npz keep it, the plan
    meets it; ``--rel-tol 0`` plans to the tolerance alone, with fewer nodes."""
    import json

    task = ROOT / "robots" / "double_pendulum_elastic" / "task.yaml"
    assert main(["plan", str(task), "--out", str(tmp_path / "a")]) == 0
    assert "target tip 5e-06 (short path)" in capsys.readouterr().out
    acc = json.loads((tmp_path / "a" / "summary.json").read_text())["accuracy"]
    assert acc["output_target"] == {"tip": pytest.approx(5e-6)} and acc["tolerance"] == 1e-4
    assert acc["estimated_output_error"]["tip"] <= 5e-6
    back = ffplanner.Result.load(tmp_path / "a" / "result.npz")
    assert back.accuracy.output_target == acc["output_target"]
    assert main(["plan", str(task), "--rel-tol", "0", "--out", str(tmp_path / "b")]) == 0
    alone = json.loads((tmp_path / "b" / "summary.json").read_text())["accuracy"]
    assert alone["output_target"] == {"tip": 1e-4} and alone["nodes"] < acc["nodes"]


def test_accuracy_options_are_validated():
    for bad in ({"tolerance": -1.0}, {"max_nodes": 2}, {"zigzag_limit": 1.5}, {"relative": -1e-4}):
        with pytest.raises(ConfigError):
            AccuracyOptions(**bad)
    with pytest.raises(ConfigError, match="--tol"):
        serial_task(tol=-1.0)
    with pytest.raises(ConfigError, match="--rel-tol"):
        serial_task(rel_tol=1.5)


def test_a_short_position_path_gets_a_tolerance_relative_to_its_extent():
    """The serial task's cart runs 2 m, its tip along a half circle of radius 1 m (a 2 m by
    1 m box, √5 m): ``relative`` times that, between a twentieth of the tolerance and the
    tolerance itself; the same for the tip of the Kinova, whose orientation keeps the
    tolerance."""
    problem = serial_task().problem
    system, ref = problem.system, problem.reference

    def limits(**kw):
        return AccuracyOptions(tolerance=1e-4, **kw).resolved(system, ref).targets()

    assert limits(relative=1e-4) == {"cart": 1e-4, "tip": 1e-4}  # long paths: the tolerance
    tight = limits(relative=2e-5)
    assert tight["cart"] == pytest.approx(4e-5) and tight["tip"] == pytest.approx(2e-5 * 5**0.5)
    assert limits(relative=1e-8) == pytest.approx({"cart": 5e-6, "tip": 5e-6})  # the floor
    assert limits(relative=0.0) == {"cart": 1e-4, "tip": 1e-4}
    assert AccuracyOptions(tolerance=0.0).resolved(system, ref).targets() == {}  # given grid
    kinova = ffplanner.load_task(ROOT / "robots" / "kinova_elastic" / "task.yaml")
    k = kinova.accuracy.resolved(kinova.problem.system, kinova.problem.reference).targets()
    # the arc of radius 0.1 m from 180° to 60° spans 0.15 m along x and 0.1 m along
    # (0, 0.6, 0.8): a box of 0.15 m by 0.06 m by 0.08 m
    assert k["hand"] == pytest.approx(1e-4 * np.linalg.norm([0.15, 0.06, 0.08]), rel=1e-3)
    assert k["hand_rot"] == 1e-4


def test_the_pursuit_of_a_target_stops_where_the_estimate_stops_falling_or_time_runs_out():
    """Levels within the tolerance, short of a 1e-5 target: the best is kept; the pursuit
    stops when a level gains less than GAIN, or after TIME_FACTOR times the time the
    tolerance took (at least TIME_MIN)."""
    from types import SimpleNamespace

    from ffplanner.analysis.targets import GAIN, TIME_FACTOR, TIME_MIN, TargetPursuit

    acc = AccuracyOptions(tolerance=1e-4, output_target=(("tip", 1e-5),))

    def level(err):
        return SimpleNamespace(estimated_output_error={"tip": err})

    p = TargetPursuit()
    assert p.record(acc, "a", level(8e-5), 1.0) is None
    assert p.record(acc, "b", level(8e-5 * GAIN * 0.99), 1.5) is None
    why = p.record(acc, "c", level(8e-5 * GAIN**2 * 1.01), 2.0)
    assert why is not None and "stopped falling" in why and p.best[0] == "c"
    assert p.record(acc, "d", level(9e-5), 2.2) is not None and p.best[0] == "c"
    note = p.note(acc, why)
    assert "'tip'" in note and "1e-05" in note and f"{8e-5 * GAIN**2 * 1.01:.3g}" in note
    slow = TargetPursuit()
    assert slow.record(acc, "a", level(8e-5), 1.0) is None
    late = max(TIME_FACTOR * 1.0, 1.0 + TIME_MIN) + 0.1
    assert slow.record(acc, "b", level(2e-5), late) is not None


def test_persistent_oscillation_is_told_apart_from_an_unresolved_mode():
    """Two oscillating levels that both resolve the zero dynamics and whose zig-zag did
    not halve: the scheme's own oscillation (refinement stops); otherwise not."""
    from ffplanner.analysis.refine_reasons import persistent_oscillation

    assert persistent_oscillation([(100, 1.7, 0.3)], 1.0) is None
    assert persistent_oscillation([(100, 1.7, 0.6), (199, 1.7, 0.3)], 1.0) is None  # coarse unresolved
    assert persistent_oscillation([(100, 1.7, 0.0), (199, 1.7, 0.0)], 1.0) is None  # no advice
    assert persistent_oscillation([(100, 1.7, 0.3), (199, 0.8, 0.15)], 1.0) is None  # it shrinks
    # the default UR5's idle wrist: 0.40 -> 0.23 shrinks, slowly (converged at 1076 nodes)
    assert persistent_oscillation([(269, 0.40, 0.3), (538, 0.23, 0.15)], 0.5) is None
    why = persistent_oscillation([(100, 1.7, 0.3), (199, 1.5, 0.15)], 1.0)
    assert why is not None and "rho_inf = 1" in why and "199" in why
    other = persistent_oscillation([(100, 1.7, 0.3), (199, 1.5, 0.15)], 0.5)
    assert other is not None and "rho_inf = 1" not in other
    # unresolved grids: with ρ∞ = 1 only when halving would not resolve within the cap
    coarse = [(200, 1.5, 9.6), (399, 1.3, 4.8)]  # 4.8 / 0.5 -> four halvings, 6369 nodes
    assert persistent_oscillation(coarse, 1.0, max_nodes=6369) is None
    assert persistent_oscillation(coarse, 0.5, max_nodes=4000) is None
    assert persistent_oscillation([(200, 1.5, 9.6), (399, 0.9, 4.8)], 1.0, max_nodes=4000) is None
    capped = persistent_oscillation(coarse, 1.0, max_nodes=4000)
    assert capped is not None and "6369 nodes" in capped and "rho_inf < 1" in capped


def test_resolving_nodes_counts_the_halvings():
    from ffplanner.analysis.refine_reasons import resolving_nodes

    assert resolving_nodes(101, 0.4) == 101
    assert resolving_nodes(101, 0.6) == 201
    assert resolving_nodes(101, 2.0) == 401
    assert resolving_nodes(101, 2.01) == 801


@pytest.mark.slow
def test_rho_inf_one_on_a_stiff_chain_ends_unresolved_before_the_fine_grids():
    """ρ∞ = 1 on the 7-link chain (zero dynamics up to ~950 1/s): the zig-zag stays on
    200, 399 and 797 nodes, and only a grid of about 6400 nodes would resolve the zero
    dynamics, over the cap; before, refinement went on to 3185 nodes, where the SQP
    failed (line_search_failed, 150 s). Now: unresolved on the coarse grids, with why."""
    task = ffplanner.load_task(ROOT / "robots" / "chain7_elastic" / "task.yaml").override(rho_inf=1.0)
    r = ffplanner.plan(task)
    assert r.status is Status.UNRESOLVED
    assert r.accuracy is not None and len(r.t) < 1000
    assert "rho_inf < 1" in r.accuracy.reason and "accuracy.max_nodes" in r.accuracy.reason
    assert r.accuracy.oscillations


def test_rho_inf_one_oscillation_ends_unresolved_early():
    """ρ∞ = 1 on the UR5 with its elastic elbow: the controls zig-zag on every grid (the
    scheme leaves its highest frequency undamped), so refinement stops as soon as two
    grids that resolve the zero dynamics show it, not at the node cap (3777 nodes, 9 s
    before), and says why."""
    task = ffplanner.load_task(ROOT / "robots" / "ur5_elastic" / "task.yaml").override(rho_inf=1.0)
    r = ffplanner.plan(task)
    assert r.status is Status.UNRESOLVED
    assert r.accuracy is not None and len(r.t) < 1000
    assert "did not shrink with the step" in r.accuracy.reason and "rho_inf < 1" in r.accuracy.reason


def test_a_burst_where_the_quintic_law_jerks_points_to_the_septic_law():
    """A control worst where the motion starts or ends, under the quintic law whose jerk
    jumps there: the reasons name the septic law; elsewhere, or with the septic law, not."""
    from ffplanner.analysis.accuracy import Oscillation
    from ffplanner.analysis.refine_reasons import time_law_note
    from ffplanner.problem.paths import Reference, time_law

    task = serial_task(nodes=100)
    ref = task.problem.reference
    hz = ref.horizon
    t = np.asarray(hz.times)
    at_start = Oscillation("joint1", 0.1, 10, hz.pre + 0.004, burst=15.0)
    midway = Oscillation("joint1", 0.1, 50, hz.pre + 0.5 * hz.motion, burst=15.0)
    note = time_law_note([at_start], ref, t)
    assert "septic" in note and "joint1" in note and f"{at_start.t:.4f}" in note
    assert time_law_note([midway], ref, t) == ""
    assert time_law_note([], ref, t) == ""
    septic = Reference(ref.paths, time_law("septic"), hz)
    assert time_law_note([at_start], septic, t) == ""


def _fail_solve(monkeypatch, which: int, zigzag: bool = False) -> list[int]:
    """Report the planner's ``which``-th solve (1-based) as ``line_search_failed`` (its
    controls given a zig-zag of their own size with ``zigzag``); returns the list the
    node count of every solve is appended to."""
    from ffplanner import planner

    solve_level = planner._solve_level
    calls: list[int] = []

    def failing(*args, **kwargs):
        result, nlp, x = solve_level(*args, **kwargs)
        calls.append(nlp.N)
        if len(calls) == which:
            result.status = ffplanner.Status.LINE_SEARCH_FAILED
            if zigzag:
                zig = np.where(np.arange(len(result.t)) % 2, 1.0, -1.0)
                result.u = result.u + np.abs(result.u).max() * zig[:, None]
        return result, nlp, x

    monkeypatch.setattr(planner, "_solve_level", failing)
    return calls


@pytest.mark.slow  # three refinement levels and a fallback: over a second
def test_a_failed_non_uniform_level_falls_back_to_the_uniform_refinement(monkeypatch):
    """A refined level whose SQP fails on a grid that resolves the fast modes, after a
    coarser plan converged: the next level is the uniform refinement of that plan (2n − 1
    nodes, warm from it), and the plan ends converged within the tolerance. The real case
    was the UR5 with its shoulder elastic and rest rows at both ends (scripts/arms.py
    ur5_shoulder --rest, ``rel_tol=0``): its non-uniform 304-node level stopped after 116
    and 231 converged, and the uniform 461 converged warm. Since a start transient is
    halved only where it is, that case goes 116 → 196 → 267 and every level converges,
    so here the failure is injected: the serial task (100 → 397 → 692) with its third
    solve reported as ``line_search_failed``."""
    task = ffplanner.load_task(SERIAL_TASK)  # default refinement: 100 → 397 → 692
    calls = _fail_solve(monkeypatch, 3)
    r = ffplanner.plan(task)
    levels = r.accuracy.levels
    assert r.converged, (r.status, r.accuracy.reason)
    assert levels[2].status == "line_search_failed" and levels[2].nodes == calls[2]
    before = max(lv.nodes for lv in levels[:2] if lv.status == "converged")
    assert levels[3].nodes == 2 * before - 1 and levels[3].status == "converged"
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance
    assert np.all(midpoint_zigzag(r.u) <= 0.15)


@pytest.mark.slow  # four refinement levels: about a second
def test_a_failed_level_for_the_targets_ends_the_pursuit(monkeypatch):
    """A level that refines for the relative target and whose SQP fails, its controls
    zig-zagging, ends the refinement with the best plan within the tolerance (converged,
    the target noted) instead of halving the failed grid again. Injected on the double
    pendulum (60 → 97 → 118 meets the tolerance → 471 for its 5e-6 m target): the fourth
    solve is reported ``line_search_failed`` with a zig-zag on its control. A random
    8-link chain (c = 18.6 N m/rad, d = 0.0065 N m s/rad) spent 88 s on three such halvings
    (642, 1287, 2576 nodes, all failed) before returning its 348-node plan."""
    task = ffplanner.load_task(ROOT / "robots" / "double_pendulum_elastic" / "task.yaml")
    calls = _fail_solve(monkeypatch, 4, zigzag=True)
    r = ffplanner.plan(task)
    levels = r.accuracy.levels
    assert len(calls) == 4, calls  # no finer grid after the failed one
    assert r.converged, (r.status, r.accuracy.reason)
    assert levels[-1].status == "line_search_failed" and levels[-1].nodes == calls[3]
    assert len(r.t) == calls[2] and str(calls[3]) in r.accuracy.reason
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance
