"""The playback draws every output at its true place: world positions, ``relative_to``
and ``offset`` outputs, orientations as triads; locked joints at their value; compact
meshes; a camera that sees the robot and its motion.

The runs here are the quasi-static initial guesses packaged as results (no SQP): the
servo constraints hold at every node (IK), so desired and achieved markers must
coincide wherever they are drawn right, and a marker drawn in the wrong frame is
centimetres to metres off.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from _viz_helpers import decode

import ffplanner
from ffplanner.planner import make_result
from ffplanner.run.result import Result
from ffplanner.run.run_info import RunInfo
from ffplanner.solvers import sqp
from ffplanner.solvers.sqp import Status
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import transcribe
from ffplanner.viz.outputs import output_markers, overlay
from ffplanner.viz.page import offline_visualizer, playback_html
from ffplanner.viz.run_model import joint_placements, robot_models
from ffplanner.viz.scene import build_scene, camera_view

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def guess_result(task: ffplanner.Task) -> Result:
    """The task's initial guess packaged as the planner packages a plan (its run record
    carries what the playback reads: URDF, package folders, output frames, plane)."""
    nlp = transcribe(task.problem, task.transcription)
    x0 = rigid_guess(nlp, task.problem.seed)
    guess = sqp.SQPResult(
        x=x0,
        y=np.zeros(nlp.n_eq),
        z=np.zeros(nlp.n_in),
        status=Status.MAX_ITERATIONS,
        iterations=0,
        history=[],
    )
    return make_result(nlp, guess, 0.0)


def _panda_task(tmp_path: Path, nodes: int = 12) -> ffplanner.Task:
    """Locked fingers at different openings, a hand position, its full orientation, a
    finger relative to the hand, and a point offset 5 cm from the flange."""
    system = yaml.safe_load((ROOT / "robots" / "panda_elastic" / "system.yaml").read_text())
    system.pop("actuated")
    system["locked"] = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}
    system["outputs"] = {"hand": system["outputs"]["hand"], "hand_rot": system["outputs"]["hand_rot"]}
    (tmp_path / "system.yaml").write_text(yaml.safe_dump(system, sort_keys=False))
    task = yaml.safe_load((ROOT / "robots" / "panda_elastic" / "task.yaml").read_text())
    task["horizon"]["nodes"] = nodes
    for k in ("finger_left", "finger_right"):
        task["paths"].pop(k)
    task["initial_guess"]["seed"] = {
        k: v for k, v in task["initial_guess"]["seed"].items() if "finger" not in k
    }
    task["objective"] = [{"type": "passive_motion"}]
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task, sort_keys=False))
    return ffplanner.load_task(tmp_path / "task.yaml").override(tol=0)


def _relative_task(tmp_path: Path) -> ffplanner.Task:
    """UR5: the tool position in the shoulder's frame (relative_to), the wrist-3 point 5 cm
    off its axis (offset) and the tool orientation about one axis."""
    system = {
        "robot": "ur5",
        "gravity": [0.0, 0.0, -9.81],  # every joint actuated
        "outputs": {
            "tool_f": {"frame": "tool0", "relative_to": "shoulder_link", "components": ["x", "y"]},
            "pt": {"frame": "wrist_3_link", "offset": [0.05, 0.0, 0.0], "components": ["z"]},
            "rot": {
                "frame": "tool0",
                "kind": "orientation",
                "components": ["x", "z"],
                "reference_rpy": [2.52, 0.0, -1.57],
            },
        },
    }
    (tmp_path / "system.yaml").write_text(yaml.safe_dump(system, sort_keys=False))
    s = ffplanner.System.from_file(tmp_path / "system.yaml")
    q = s.q_rest.copy()
    seed = {
        "shoulder_lift_joint": -1.3,
        "elbow_joint": 1.65,
        "wrist_1_joint": -1.25,
        "wrist_2_joint": -1.5708,
    }
    for j, v in seed.items():
        q[s.model.joints[s.model.getJointId(j)].idx_q] = v
    y = [float(a) for a in s.output(q)]
    task = {
        "system": "system.yaml",
        "horizon": {"pre": 0.1, "motion": 0.4, "post": 0.1, "nodes": 10},
        "paths": {
            "tool_f": {"type": "line", "start": y[0:2], "end": [y[0] + 0.02, y[1]]},
            "pt": {"type": "hold", "point": y[2:3]},
            "rot": {"type": "hold", "point": y[3:5]},
        },
        "objective": [{"type": "control_effort", "weight": 1e-4}],  # 6 actuators, 5 rows
        "initial_guess": {"seed": seed},
    }
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task, sort_keys=False))
    return ffplanner.load_task(tmp_path / "task.yaml").override(tol=0)


def _markers(result):
    model, _ = robot_models(result)
    return model, output_markers(result, model, joint_placements(result, model), overlay(result))


def test_relative_offset_and_orientation_outputs_are_drawn_at_their_place(tmp_path):
    result = guess_result(_relative_task(tmp_path))
    model, markers = _markers(result)
    assert set(markers) == {"tool_f", "pt", "rot"}
    P = joint_placements(result, model)
    tool = (
        P[:, model.frames[model.getFrameId("tool0")].parentJoint]
        @ model.frames[model.getFrameId("tool0")].placement.homogeneous
    )[:, :3, 3]
    # relative_to: the desired point in the world is the tool (the guess meets y_des)
    np.testing.assert_allclose(markers["tool_f"].achieved, tool, atol=1e-12)
    np.testing.assert_allclose(markers["tool_f"].desired, tool, atol=1e-8)
    # the drawn desired point, seen from the shoulder frame, is the prescribed path
    from ffplanner.viz.outputs import frame_transforms

    Ts = frame_transforms(model, P, "shoulder_link")
    local = np.einsum("nji,nj->ni", Ts[:, :3, :3], markers["tool_f"].desired - Ts[:, :3, 3])
    cols = [result.output_names.index(f"tool_f.{c}") for c in "xy"]
    np.testing.assert_allclose(local[:, :2], result.y_des[:, cols], atol=1e-8)
    assert np.ptp(result.y_des[:, cols[0]]) == pytest.approx(0.02)
    # offset: the point 5 cm from the wrist-3 axis, not the link origin
    w3 = model.frames[model.getFrameId("wrist_3_link")]
    origin = (P[:, w3.parentJoint] @ w3.placement.homogeneous)[:, :3, 3]
    assert np.allclose(np.linalg.norm(markers["pt"].achieved - origin, axis=1), 0.05)
    np.testing.assert_allclose(markers["pt"].desired, markers["pt"].achieved, atol=1e-8)
    # orientation: triads at the tool, desired = achieved rotation (not a path near 0)
    m = markers["rot"]
    assert m.kind == "orientation"
    np.testing.assert_allclose(m.achieved, tool, atol=1e-12)
    np.testing.assert_allclose(m.rot_desired, m.rot_achieved, atol=1e-7)


def test_locked_panda_page_is_small_fast_and_framed(tmp_path):
    result = guess_result(_panda_task(tmp_path))
    model, markers = _markers(result)
    assert model.nq == result.q.shape[1] == 7
    assert set(markers) == {"hand", "hand_rot"}
    t0 = time.perf_counter()
    vis = offline_visualizer()
    scene = build_scene(vis, result)
    cmds = decode(vis.window.messages())
    elapsed = time.perf_counter() - t0
    # the fingers are drawn at their locked openings: 3 cm and 1 cm from the hand axis
    objs = {c["path"].rsplit("/", 1)[-1]: c for c in cmds if c["type"] == "set_transform"}
    left = next(v for k, v in objs.items() if "leftfinger" in k)["matrix"]
    right = next(v for k, v in objs.items() if "rightfinger" in k)["matrix"]
    assert np.hypot(left[12], left[13]) == pytest.approx(0.03, abs=1e-9)
    assert np.hypot(right[12], right[13]) == pytest.approx(0.01, abs=1e-9)
    # meshes as binary buffers, a few thousand faces per link; no COLLADA text
    kinds = [
        c["object"]["geometries"][0]["type"]
        for c in cmds
        if c["type"] == "set_object" and c["object"].get("geometries")
    ]
    assert "_meshfile_geometry" not in kinds and kinds.count("BufferGeometry") >= 10
    page = playback_html(result)
    assert len(page) < 3_000_000, len(page)
    assert elapsed < 5.0
    # the camera sees every frame and marker of the motion
    view = camera_view(scene)
    c, p = np.array(view["target"]), np.array(view["position"])
    pts = scene.points
    d = np.linalg.norm(p - c)
    axis = (c - p) / d
    rel = pts - p
    along = rel @ axis
    off = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    assert np.all(along > 0) and np.all(np.degrees(np.arctan2(off, along)) < 37.5)
    assert d < 6.0 * np.ptp(pts, axis=0).max()  # and is not far away either


# ------------------------------------------------------------- joints.png, Lie groups
def test_continuous_joints_are_plotted_as_angles_like_the_revolute_model():
    from ffplanner.viz.plots import joint_figure, joint_series

    cont = guess_result(
        ffplanner.load_task(ROOT / "robots" / "serial_cart_continuous" / "task.yaml").override(tol=0)
    )
    rev = guess_result(ffplanner.load_task(ROOT / "robots" / "serial_cart" / "task.yaml").override(tol=0))
    assert cont.q.shape[1] == 6 and len(cont.coordinate_names) == 4
    labels, values, units, joints = joint_series(cont)
    assert labels == rev.coordinate_names and joints == labels
    assert units == ["m", "rad", "rad", "rad"]
    np.testing.assert_allclose(values, rev.q, atol=1e-9)  # the same angles, same columns
    fig = joint_figure([cont])
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert ylabels[3].startswith("joint3 (passive)") and "[rad]" in ylabels[3]


def test_floating_base_is_plotted_as_position_and_rpy():
    import pinocchio as pin

    from ffplanner.model.load import load_system
    from ffplanner.viz.plots import joint_series

    s = load_system("ur5", {"base": {}}, {"tool": {"frame": "tool0", "components": ["x"]}}, base="free-flyer")
    rng = np.random.default_rng(3)
    Q = []
    for _ in range(5):
        q = pin.randomConfiguration(s.model, -np.ones(s.nq), np.ones(s.nq))
        q[3:7] = rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        Q.append(q)
    Q = np.array(Q)
    r = Result(
        t=np.arange(5.0),
        q=Q,
        v=np.zeros((5, s.nv)),
        qdd=np.zeros((5, s.nv)),
        a=np.zeros((5, s.nv)),
        lam=np.zeros((5, 0)),
        u=np.zeros((5, s.nu)),
        y=np.zeros((5, 1)),
        y_des=np.zeros((5, 1)),
        joint_names=s.joint_names,
        coordinate_names=s.coordinate_names,
        actuator_names=list(s.actuated),
        output_names=["tool.x"],
        passive_names=["base"],
        passive_index=[0],
        status=Status.CONVERGED,
        iterations=0,
        objective=0.0,
        info=RunInfo(urdf=s.urdf),
    )
    labels, values, units, joints = joint_series(r)
    assert labels[:6] == ["base.x", "base.y", "base.z", "base.roll", "base.pitch", "base.yaw"]
    assert labels[6:] == s.joint_names[1:] and units[:6] == ["m"] * 3 + ["rad"] * 3
    for k in range(5):
        R = pin.Quaternion(Q[k, 6], Q[k, 3], Q[k, 4], Q[k, 5]).toRotationMatrix()
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*values[k, 3:6]), R, atol=1e-9)
    np.testing.assert_allclose(values[:, :3], Q[:, :3])
    np.testing.assert_allclose(values[:, 6:], Q[:, 7:])
