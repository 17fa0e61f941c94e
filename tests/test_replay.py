"""Replay of the serial reference run: an independent forward simulation of u(t)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from factories import given_grid_task, serial_task

from ffplanner.analysis.linearization import ClosedChainError
from ffplanner.analysis.lqr import LQRWeights
from ffplanner.analysis.replay import (
    ReplayOptions,
    check_consistency,
    forward_dynamics,
    replay,
    system_for_run,
    write_replay,
)
from ffplanner.cli import main
from ffplanner.errors import ConfigError
from ffplanner.model.system import System
from ffplanner.planner import plan
from ffplanner.run.result import write_run

TASK = Path(__file__).resolve().parents[1] / "robots" / "serial_cart" / "task.yaml"


@pytest.fixture(scope="module")
def task():
    return serial_task()


@pytest.fixture(scope="module")
def run100(serial_result):
    assert serial_result.converged
    return serial_result


def test_forward_dynamics_inverts_the_equations_of_motion(task):
    """ABA + hand-added springs/dampers against RNEA + K, D at seeded random states."""
    sys = task.problem.system
    data = sys.model.createData()
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, sys.nq)
        v = rng.uniform(-2.0, 2.0, sys.nv)
        u = rng.uniform(-50.0, 50.0, sys.nu)
        qdd = forward_dynamics(sys, data, q, v, u)
        assert np.abs(sys.dynamics(q, v, qdd, u)).max() < 1e-9
        # the spring and the damper act: without them the acceleration differs
        bare = System(
            sys.model,
            sys.actuated,
            [replace(p, stiffness=0.0, damping=0.0) for p in sys.passive],
            sys.outputs,
            gravity=np.array(sys.model.gravity.linear),
        )
        assert np.abs(forward_dynamics(bare, data, q, v, u) - qdd).max() > 1e-3


def test_replay_deviation_is_bounded_on_the_reference_run(task, run100):
    rep = replay(
        run100, task.problem.system, ReplayOptions(samples_per_interval=4), reference=task.problem.reference
    )
    tip, cart = rep.max_deviation("tip"), rep.max_deviation("cart")
    # an independent transcription: ~3.5 mm at N = 100 (measured 3.87 mm); an exact replay is impossible
    # (O(h^2) scheme error), so the deviation is also bounded from below.
    assert 1e-4 < tip < 6e-3
    assert cart < 4e-3
    assert rep.stats["outputs"]["tip"]["rms"] < tip
    assert rep.t[0] == 0.0 and rep.t[-1] == pytest.approx(run100.t[-1])
    assert len(rep.t) == 4 * (len(run100.t) - 1) + 1
    # the replay starts from the planned state
    assert np.allclose(rep.q[0], run100.q[0]) and np.allclose(rep.v[0], run100.v[0])


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_replay_sees_wrong_controls(task, run100):
    """A 2 % error in the feed-forward shows up as a much larger deviation."""
    bad = replace(run100, u=run100.u * 1.02)
    rep_ok = replay(run100, task.problem.system)
    rep_bad = replay(bad, task.problem.system, check=False)
    assert rep_bad.max_deviation("tip") > 5 * rep_ok.max_deviation("tip")


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_replay_converges_with_the_grid(task, run100):
    t50 = task.override(nodes=50)
    r50 = plan(t50)
    assert r50.converged
    e50 = replay(r50, t50.problem.system).max_deviation("tip")
    e100 = replay(run100, task.problem.system).max_deviation("tip")
    order = np.log2(e50 / e100)
    assert 1.6 < order < 2.6  # generalized-alpha is second order (measured 2.05)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_stabilized_replay_is_second_order_too(task):
    """The stabilized run's u is closer to stable inversion, but its replay is not
    closer to the path (measured 20.1 / 4.97 mm at N = 50 / 100 against 16.1 / 3.87):
    both are second order."""
    dev = {}
    for n in (50, 100):
        t = task.override(nodes=n, stabilized=True)
        r = plan(t)
        assert r.converged
        dev[n] = replay(r, t.problem.system).max_deviation("tip")
    assert 1.6 < np.log2(dev[50] / dev[100]) < 2.6
    assert dev[100] < 8e-3


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_feedforward_plus_weak_pd_beats_pd_alone(task, run100):
    sys = task.problem.system
    ff_pd = replay(run100, sys, ReplayOptions(kp=100.0, kd=20.0))
    pd = replay(run100, sys, ReplayOptions(kp=100.0, kd=20.0, feedforward=False))
    assert ff_pd.max_deviation("tip") < 5e-3
    assert pd.max_deviation("tip") > 100 * ff_pd.max_deviation("tip")


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_auto_integrator_is_implicit_where_the_feedback_is_stiff(serial60):
    """Stiff PD (kd 2000 N m s/rad) puts h·ρ(A − B G) far outside DOP853's stability
    region: ``auto`` picks Radau, and the replay agrees with the explicit one in fewer
    evaluations; with weak PD it stays explicit."""
    task, res = serial60
    sys = task.problem.system
    stiff = replay(res, sys, ReplayOptions(kp=100.0, kd=2000.0))
    explicit = replay(res, sys, ReplayOptions(kp=100.0, kd=2000.0, method="DOP853"))
    assert stiff.stats["integrator"]["method"] == "Radau"
    assert stiff.stats["integrator"]["max_step_stiffness"] > 50.0
    for out in ("cart", "tip"):
        assert stiff.max_deviation(out) == pytest.approx(explicit.max_deviation(out), rel=1e-6)
    assert stiff.stats["nfev"] < 0.5 * explicit.stats["nfev"]
    weak = replay(res, sys, ReplayOptions(kp=100.0, kd=20.0))
    assert weak.stats["integrator"]["method"] == "DOP853"


def test_system_mismatch_is_detected(task, run100):
    sys = task.problem.system
    soft = System(
        sys.model,
        sys.actuated,
        [replace(p, stiffness=20.0) for p in sys.passive],
        sys.outputs,
        gravity=np.array(sys.model.gravity.linear),
    )
    assert check_consistency(sys, run100) < 1e-8
    with pytest.raises(ConfigError, match="does not reproduce the planned dynamics"):
        replay(run100, soft)


def test_bad_options():
    with pytest.raises(ConfigError, match="method"):
        ReplayOptions(method="Euler")
    with pytest.raises(ConfigError, match="kp"):
        ReplayOptions(kp=-1.0)
    with pytest.raises(ConfigError, match="samples_per_interval"):
        ReplayOptions(samples_per_interval=0)
    with pytest.raises(ConfigError, match="lqr_weights"):
        ReplayOptions(lqr=True, lqr_weights={"position": 1.0})
    with pytest.raises(ConfigError, match="'lqr'"):
        ReplayOptions(lqr="yes")


def test_sampling_between_nodes_needs_the_reference(task, run100):
    with pytest.raises(ConfigError, match="reference"):
        replay(run100, task.problem.system, ReplayOptions(samples_per_interval=3))


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_write_replay_adds_files_and_leaves_the_run_intact(tmp_path, task, run100):
    run = write_run(run100, tmp_path / "run")
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run.iterdir()}
    rep = replay(run100, task.problem.system)
    write_replay(run, {"feedforward": rep})
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run.iterdir()}
    assert set(after) == set(before) | {"replay.json", "replay.png"}
    assert all(after[k] == v for k, v in before.items())
    doc = json.loads((run / "replay.json").read_text())
    assert doc["feedforward"]["outputs"]["tip"]["max"] == pytest.approx(rep.max_deviation("tip"))
    assert (run / "replay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_cli_replay(tmp_path, run100, capsys):
    run = write_run(run100, tmp_path / "run")
    assert main(["replay", str(run), "--task", str(TASK), "--kp", "100", "--kd", "20"]) == 0
    doc = json.loads((run / "replay.json").read_text())
    assert set(doc) == {"feedforward", "feedforward+pd", "pd_only"}
    assert doc["pd_only"]["outputs"]["tip"]["max"] > doc["feedforward+pd"]["outputs"]["tip"]["max"]
    # found through the system.yaml beside the run's URDF (no --task)
    result, sys, ref = system_for_run(run)
    assert ref is None and sys.joint_names == result.joint_names
    assert main(["replay", str(run), "--kp", "1,2"]) == 2
    assert "one per actuator" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "nothing")]) == 2


FOURBAR = TASK.parents[1] / "fourbar" / "task.yaml"


def test_constrained_dynamics_satisfies_the_dae():
    """KKT accelerations: EoM with B^T lambda, and B qdd + Bdot v = 0 (Bdot v by differences)."""
    import pinocchio as pin

    from ffplanner.analysis.replay import constrained_dynamics

    sys = given_grid_task(FOURBAR).problem.system
    data = sys.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = rng.uniform(-1.0, 1.0, sys.nq)
        v = rng.uniform(-1.0, 1.0, sys.nv)
        u = rng.uniform(-2.0, 2.0, sys.nu)
        qdd, lam = constrained_dynamics(sys, data, q, v, u, omega=0.0)
        _, B = sys.closure(q)
        assert np.abs(sys.dynamics(q, v, qdd, u) + B.T @ lam).max() < 1e-9
        eps = 1e-6
        Bdot_v = (
            (
                sys.closure(pin.integrate(sys.model, q, eps * v))[1]
                - sys.closure(pin.integrate(sys.model, q, -eps * v))[1]
            )
            @ v
            / (2 * eps)
        )
        assert np.abs(B @ qdd + Bdot_v).max() < 1e-6


def test_closed_loop_replay_keeps_the_loop_closed(tmp_path, capsys):
    task = given_grid_task(FOURBAR)
    res = plan(task)
    assert res.converged
    sys = task.problem.system
    ff = replay(res, sys)
    assert ff.stats["max_closure_violation"] < 1e-9
    assert ff.stats["open_loop"]["unstable"] is None  # not linearized: a DAE
    with pytest.raises(ClosedChainError, match="open-chain"):
        replay(res, sys, ReplayOptions(lqr=True))
    run = write_run(res, tmp_path / "fourbar")
    assert main(["replay", str(run), "--task", str(FOURBAR), "--lqr"]) == 2
    assert "open-chain" in capsys.readouterr().err and not (run / "replay.json").exists()
    ff_pd = replay(res, sys, ReplayOptions(kp=5.0, kd=0.5))
    pd = replay(res, sys, ReplayOptions(kp=5.0, kd=0.5, feedforward=False))
    assert pd.max_deviation("point") > 20 * ff_pd.max_deviation("point")


@pytest.mark.slow
def test_lie_group_replay_matches_the_euclidean_one(tmp_path):
    """joint1 as a URDF 'continuous' joint (nq = 5, nv = 4): same machine, same replay."""
    import shutil

    for name in ("robot.urdf", "system.yaml", "task.yaml"):
        shutil.copy(TASK.parent / name, tmp_path / name)
    urdf = tmp_path / "robot.urdf"
    text = urdf.read_text()
    assert '<joint name="joint1" type="revolute">' in text
    urdf.write_text(
        text.replace('<joint name="joint1" type="revolute">', '<joint name="joint1" type="continuous">')
    )
    flat = given_grid_task(TASK).override(nodes=40)
    lie = given_grid_task(tmp_path / "task.yaml").override(nodes=40)
    assert lie.problem.system.nq == 5 and lie.problem.system.nv == 4
    r_flat, r_lie = plan(flat), plan(lie)
    assert r_flat.converged and r_lie.converged
    for opts in (ReplayOptions(), ReplayOptions(kp=100.0, kd=20.0), ReplayOptions(lqr=True)):
        a = replay(r_flat, flat.problem.system, opts)
        b = replay(r_lie, lie.problem.system, opts)
        assert b.max_deviation("tip") == pytest.approx(a.max_deviation("tip"), rel=1e-6)
        assert np.allclose(a.y, b.y, atol=1e-9)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_absolute_formulation_run_replays_on_the_minimal_tree(task):
    """An absolute-coordinate run (16 coordinates) replays on the 4-coordinate tree."""
    from ffplanner.analysis.replay import minimal_view

    t = task.override(nodes=50, formulation="absolute")
    res = plan(t)
    assert res.converged and res.q.shape[1] > t.problem.system.nq
    view, absolute = minimal_view(res, t.problem.system)
    assert absolute and view.q.shape == (50, 4)
    assert np.allclose(
        np.array([t.problem.system.output(q) for q in view.q]), res.y_des, atol=1e-9
    )  # the joint coordinates of the run, exactly on the path
    rep = replay(res, t.problem.system)
    assert "absolute" in rep.stats["formulation"]
    assert 1e-4 < rep.max_deviation("tip") < 0.05
    assert rep.stats["open_loop"]["unstable"] is False  # linearized on the minimal tree
    lqr = replay(res, t.problem.system, ReplayOptions(lqr=True))
    assert lqr.max_deviation("tip") < rep.max_deviation("tip")
    with pytest.raises(ConfigError, match="coordinates"):
        minimal_view(replace(res, info=replace(res.info, formulation="minimal")), t.problem.system)


# ------------------------------------------------------------ unstable open loops, LQR
UR5 = TASK.parents[1] / "ur5_elastic" / "task.yaml"


@pytest.fixture(scope="module")
def serial60():
    """The serial reference task on its given uniform grid of 60 nodes."""
    task = serial_task(nodes=60, tol=0)
    res = plan(task)
    assert res.converged and len(res.t) == 60
    return task, res


@pytest.fixture(scope="module")
def ur5():
    """UR5, elbow passive and elastic, gravity on: an unstable open loop (~4 1/s)."""
    task = given_grid_task(UR5).override(nodes=60, tol=0)
    res = plan(task)
    assert res.converged
    return task, res


def test_instability_report_fires_on_the_ur5_and_not_on_the_serial_machine(serial60, ur5):
    serial = replay(serial60[1], serial60[0].problem.system).stats["open_loop"]
    arm = replay(ur5[1], ur5[0].problem.system).stats["open_loop"]
    assert serial["unstable"] is False and serial["growth_factor"] < 0.5 * serial["threshold"]
    assert arm["unstable"] is True and arm["growth_factor"] > 3 * arm["threshold"]
    assert 3.0 < arm["rate_per_s"] < 6.0 and arm["t_s"] > 1.0  # measured 4.05 1/s
    assert np.log(arm["growth_factor"]) == pytest.approx(
        arm["rate_per_s"] * (arm["t_s"] - ur5[1].t[0]), rel=1e-9
    )


@pytest.mark.slow
def test_lqr_replay_measures_the_feedforward_on_an_unstable_arm(ur5):
    task, res = ur5
    sys = task.problem.system
    ff = replay(res, sys)
    ff_lqr = replay(res, sys, ReplayOptions(lqr=True), check=False)
    lqr = replay(res, sys, ReplayOptions(lqr=True, feedforward=False), check=False)
    # open loop: the instability (measured 409 mm); with LQR: the feed-forward's own
    # error (4.2 mm, second order in h); LQR alone: no feed-forward (167 mm)
    assert ff_lqr.max_deviation("tool") < 0.03 * ff.max_deviation("tool")
    for out in ("tool", "tool_rot"):
        assert lqr.max_deviation(out) > 10 * ff_lqr.max_deviation(out)
    assert ff_lqr.stats["lqr"]["closed_loop_growth_factor"] < 1.5
    assert ff_lqr.summary()["options"]["lqr"] is True
    # stiffer weights track the planned states more tightly, the feed-forward matters less
    stiff = replay(
        res,
        sys,
        ReplayOptions(lqr=True, feedforward=False, lqr_weights=LQRWeights(position=0.01, velocity=0.1)),
        check=False,
    )
    assert stiff.max_deviation("tool") < 0.5 * lqr.max_deviation("tool")


def _split(res, intervals):
    """The same plan with a node inserted in the middle of each of ``intervals``: u linear
    between the nodes, so the applied u(t) is unchanged (``Result.sample``: q, v cubic
    Hermite, the rest linear)."""
    names = ("t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des")
    rows = {k: [] for k in names}
    for k in range(len(res.t)):
        for name in names:
            rows[name].append(getattr(res, name)[k])
        if k in intervals:
            tm = 0.5 * (res.t[k] + res.t[k + 1])
            mid = res.sample(tm)
            rows["t"].append(tm)
            for name in names[1:]:
                rows[name].append(
                    mid[name][0] if name in mid else 0.5 * (getattr(res, name)[k] + getattr(res, name)[k + 1])
                )
    return replace(res, **{k: np.array(v) for k, v in rows.items()})


def test_non_uniform_grid_replays_the_same_controls(serial60):
    """Nodes inserted in 20 of the 59 intervals (steps h and h/2 mixed): the
    feed-forward replay at the original nodes is unchanged."""
    task, res = serial60
    fine = _split(res, set(range(10, 50, 2)))
    steps = np.diff(fine.t)
    assert len(fine.t) == 80 and steps.max() / steps.min() == pytest.approx(2.0)
    sys = task.problem.system
    a = replay(res, sys)
    b = replay(fine, sys, check=False)
    keep = np.isin(fine.t, res.t)
    assert np.abs(b.y[keep] - a.y).max() < 1e-8
    assert np.abs(b.error[keep] - a.error).max() < 1e-8
    lqr = replay(fine, sys, ReplayOptions(lqr=True), check=False)
    assert lqr.max_deviation("tip") < a.max_deviation("tip")


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_cli_replay_lqr(tmp_path, ur5, capsys):
    task, res = ur5
    run = write_run(res, tmp_path / "ur5")
    assert main(["replay", str(run), "--task", str(UR5), "--lqr", "--samples", "1", "--no-plot"]) == 0
    out = capsys.readouterr().out
    doc = json.loads((run / "replay.json").read_text())
    assert set(doc) == {"feedforward", "feedforward+lqr", "lqr_only"}
    ol = doc["feedforward"]["open_loop"]
    assert ol["unstable"] is True
    assert f"x{ol['growth_factor']:.3g}" in out and "UNSTABLE" in out
    dev = {k: doc[k]["outputs"]["tool"]["max"] for k in doc}
    assert dev["feedforward+lqr"] < 0.03 * dev["feedforward"]
    assert dev["lqr_only"] > 10 * dev["feedforward+lqr"]
    assert doc["feedforward+lqr"]["options"]["lqr"] is True
