"""Arms of example-robot-data nobody prepared for: names shared by a link and a joint,
and default plans of unseen arms with an elastic joint under gravity (docs/any-urdf.md)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from factories import arm_task, assert_pd_bars, midpoint_zigzag, robot_task_with_rest

import ffplanner
from ffplanner.analysis.boundary import END_SHARE, MOVING, moving_end, moving_start
from ffplanner.analysis.zero_dynamics import check_horizon, unstable_end_rate
from ffplanner.model import robots
from ffplanner.model.load import load_system
from ffplanner.planner import build
from ffplanner.transcription.guess import rigid_guess


def _link_position(robot: str, link: str, seed: dict[str, float]) -> np.ndarray:
    model = pin.buildModelFromUrdf(str(robots.urdf_path(robot)))
    q = pin.neutral(model)
    for name, value in seed.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(link, pin.FrameType.BODY)].translation


def test_an_output_on_a_link_that_shares_its_name_with_a_joint_is_the_link():
    """z1's link 'gripperStator' and its fixed joint, so100's link 'gripper' and the
    revolute joint 'gripper' (locked here) share their names: the output is the link."""
    seed = {"shoulder_lift": 1.2, "elbow_flex": -1.0, "wrist_flex": 0.4, "gripper": 0.3}
    for robot, frame, locked in (
        ("z1", "gripperStator", {"jointGripper": 0.0}),
        ("so100", "gripper", {"gripper": 0.3}),
    ):
        s = load_system(robot, {}, {"tool": {"frame": frame, "components": ["x", "y", "z"]}}, locked=locked)
        f = s.model.frames[s.outputs[0].frame_id]
        assert f.name == frame and f.type == pin.FrameType.BODY
        if robot == "so100":
            assert s.model.nq == 5 and not s.model.existJointName("gripper")
            q = np.array([seed.get(s.model.names[j], 0.0) for j in range(1, s.model.njoints)])
            data = s.model.createData()
            pin.framesForwardKinematics(s.model, data, q)
            want = _link_position("so100", "gripper", {k: v for k, v in seed.items()})
            assert np.allclose(data.oMf[s.outputs[0].frame_id].translation, want, atol=1e-12)


ROOT = Path(__file__).resolve().parents[1]


def test_rest_end_on_a_decaying_zero_dynamics_is_named(tmp_path, caplog):
    """rest.end on a zero dynamics without an unstable mode at the end (UR10's elbow:
    −4.3 ± 35.7j 1/s) draws a warning naming the cure; on a saddle (UR5's) it does not."""
    for robot, want in (("ur10_static", True), ("ur5_static", False)):
        task = ffplanner.load_task(robot_task_with_rest(robot, tmp_path, "{start: all, end: passive}"))
        nlp = build(task.problem, task.transcription)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="ffplanner.analysis.zero_dynamics"):
            adv = check_horizon(nlp, rigid_guess(nlp, task.problem.seed))
        assert adv is not None and adv.end.minimum_phase == want
        hit = [r.getMessage() for r in caplog.records if "rest.end" in r.getMessage()]
        assert bool(hit) == want, hit
        if want:
            assert "drop 'end' from 'rest'" in hit[0]
            # the slowest mode's decay over the horizon, which sets the rows' conditioning
            decay = np.exp(np.min(adv.end.stable.real) * nlp.horizon.duration)
            assert f"to ~{decay:.2g} of itself" in hit[0]


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_a_plan_that_leaves_a_resting_start_moving_is_noted(tmp_path):
    """Without rest rows the gravity-loaded UR5's plan starts moving (the free first
    state); the note names the joint and the rest row; with 'rest: {start: all}' no note."""
    free = ffplanner.load_task(robot_task_with_rest("ur5_static", tmp_path, None)).override(tol=0)
    r = ffplanner.plan(free)
    note = moving_start(r, free.problem.rest, free.problem.system.model.gravity.linear)
    assert note is not None and "rest: {start: all}" in note
    assert f"{np.abs(r.v[0]).max():.3g}" in note
    rested = ffplanner.load_task(ROOT / "robots" / "ur5_static" / "task.yaml").override(tol=0)
    r2 = ffplanner.plan(rested)
    assert np.abs(r2.v[0]).max() < 1e-9
    assert moving_start(r2, rested.problem.rest, rested.problem.system.model.gravity.linear) is None
    # without gravity a moving start is the bounded inverse's pre-actuation: no note
    assert moving_start(r, free.problem.rest, np.zeros(3)) is None


def _end_note(task: ffplanner.Task, r: ffplanner.Result, rate: float | None = None) -> str | None:
    rate = unstable_end_rate(r.info.zero_dynamics) if rate is None else rate
    return moving_end(r, task.problem.rest, np.asarray(task.problem.system.passive_v, dtype=int), rate)


def test_a_plan_that_ends_a_resting_path_moving_is_noted(tmp_path):
    """Without rest rows the hanging elastic double pendulum's plan ends with its elastic
    joint swinging faster and faster (the free last state lets the zero dynamics'
    unstable mode grow): the note names the joint, its speed, the growth, the mode and
    the rest row; with a decaying end it would not. With 'rest: {end: passive}' it ends
    at rest and there is no note; the serial machine ends at a speed over MOVING but
    under END_SHARE of its motion's, the truncated post-actuation: no note either."""
    free_file = robot_task_with_rest("double_pendulum_elastic", tmp_path, None)
    free = ffplanner.load_task(free_file).override(tol=0)
    r = ffplanner.plan(free)
    speed = np.abs(r.v[:, free.problem.system.passive_v[0]])
    assert speed[-1] > 2 * speed[-3] > 0  # the plan does grow there
    note = _end_note(free, r)
    rate = unstable_end_rate(r.info.zero_dynamics)
    assert rate is not None and rate > 0
    assert note is not None and "rest: {end: passive}" in note and "growing at" in note
    assert f"joint2 at {speed[-1]:.3g} rad/s" in note and f"unstable mode ({rate:.3g} 1/s)" in note
    assert _end_note(free, r, 0.0) is None  # a decaying end: the motion dies out, no note
    rested_file = robot_task_with_rest("double_pendulum_elastic", tmp_path / "b", "{end: passive}")
    rested = ffplanner.load_task(rested_file)
    r2 = ffplanner.plan(rested.override(tol=0))
    assert np.abs(r2.v[-1, rested.problem.system.passive_v]).max() < 1e-9
    assert _end_note(rested, r2) is None
    serial = ffplanner.load_task(ROOT / "robots" / "serial_cart" / "task.yaml").override(tol=0, nodes=100)
    r3 = ffplanner.plan(serial)
    vp = np.abs(r3.v[:, serial.problem.system.passive_v])
    assert MOVING < vp[-1].max() < END_SHARE * vp.max()
    assert _end_note(serial, r3) is None


@pytest.mark.slow
def test_unseen_z1_meets_the_bars_with_default_settings():
    """The Z1 as scripts/arms.py sets it up (elastic elbow, gravity, a pose output, the
    static start from the guess, 'rest: {start: all}'): the default plan converges, starts
    at rest, ends at rest by the decay of its zero dynamics (no end row), its controls are
    smooth, and weak PD on top keeps every output within 1 mm (1 mrad), a tenth of PD
    alone. (robots/xarm7_elastic passes the same checks, in 97 s on a loaded machine.)"""
    task = ffplanner.load_task(ROOT / "robots" / "z1_elastic" / "task.yaml")
    r = ffplanner.plan(task)
    assert r.converged, r.status
    s = task.problem.system
    assert np.abs(r.v[0]).max() < 1e-9
    assert np.abs(r.v[-1, s.passive_v]).max() < 1e-4 and np.abs(r.v[-1]).max() < 1e-3
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, ["tool", "tool_rot"])


UR5_SHOULDER_SYSTEM = """\
name: ur5_shoulder
robot: ur5
gravity: [0.0, 0.0, -9.81]
passive:
  shoulder_lift_joint: {stiffness: 2500.0, damping: 16.0, rest: -1.3}
outputs:
  tool: {frame: tool0, components: [x, y, z]}
  tool_rot: {frame: tool0, kind: orientation, components: [y, z],
             reference_rpy: [2.520796326806394, -2.9878419831597114e-06, -1.570794190153604]}
"""

UR5_SHOULDER_TASK = """\
name: ur5_shoulder_path
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 1.6, nodes: 116}
time_law: quintic
paths:
  tool: {type: line, start: [0.5175349992904852, 0.10914969769522, 0.2607530272806029],
         end: [0.5175349992904852, 0.20914969769522002, 0.2607530272806029]}
  tool_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [shoulder_lift_joint], weight: 1.0}
initial_guess:
  seed: {shoulder_lift_joint: -1.3, elbow_joint: 1.6, wrist_1_joint: -1.25, wrist_2_joint: -1.5708}
rest: {start: all, end: passive}
"""


@pytest.mark.slow
def test_ur5_shoulder_with_rest_rows_at_both_ends_converges_by_default(tmp_path):
    """The UR5 with its shoulder elastic and rest rows at both ends (scripts/arms.py
    ur5_shoulder --rest), the tolerance alone (``rel_tol=0``): its non-uniform 304-node
    level used to stop (line_search_failed), and the plan needed the uniform fallback
    (461 nodes, then 307). With the start transient halved where it is it goes
    116 → 196 → 267; either way it must end converged within the tolerance, smooth and
    at rest at the start (tests/test_accuracy.py injects the failure for the fallback)."""
    (tmp_path / "system.yaml").write_text(UR5_SHOULDER_SYSTEM)
    (tmp_path / "task.yaml").write_text(UR5_SHOULDER_TASK)
    task = ffplanner.load_task(tmp_path / "task.yaml").override(rel_tol=0)
    r = ffplanner.plan(task)
    assert r.converged, (r.status, r.accuracy.reason)
    assert max(r.accuracy.estimated_output_error.values()) <= task.accuracy.tolerance
    assert np.all(midpoint_zigzag(r.u) <= 0.15)
    assert np.abs(r.v[0]).max() < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize(
    "arm, post, outputs", [("twodofs", 0.8, ["tool"]), ("so101", 0.6, ["tool", "tool_rot"])]
)
def test_light_arms_on_5_cm_lines_meet_the_pd_bars_through_the_relative_target(arm, post, outputs, tmp_path):
    """TwoDofs and the SO-101 as scripts/arms.py sets them up (5 cm lines; the post-actuation
    its horizon advice gives): kp 100 holds these light arms to 0.04 and 0.6 mm alone, so a
    tenth of that needs the position to a few µm. The default target of a 5 cm path,
    5e-6 m, gets there; the tolerance alone (1e-4) stops above it."""
    task = ffplanner.load_task(arm_task(arm, tmp_path, 0.3, post))
    r = ffplanner.plan(task)
    assert r.converged, r.status
    acc = r.accuracy
    assert acc.output_target["tool"] == pytest.approx(5e-6)
    assert acc.estimated_output_error["tool"] <= 5e-6
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, outputs)
    alone = ffplanner.plan(task.override(rel_tol=0))
    assert alone.converged and alone.accuracy.estimated_output_error["tool"] > 5e-6
