"""The quasi-static initial guess (inverse kinematics + statics of the elastic joints)
and the diagnostics that name the cause: rank loss, unreachable target (in the output's
own unit)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from factories import arm_task, assert_pd_bars, midpoint_zigzag

import ffplanner
from ffplanner.errors import SingularOutputError, UnreachablePathError
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import transcribe

ROOT = Path(__file__).resolve().parents[1]


def _pose_outputs(name: str, frame: str, rpy) -> dict:
    """A system file's ``outputs``: the frame's position ``name`` and its full orientation
    ``name_rot`` about the axes of ``rpy``."""
    # two lists: one shared would be dumped as a YAML alias, which the loader refuses
    return {
        name: {"frame": frame, "components": ["x", "y", "z"]},
        f"{name}_rot": {
            "frame": frame,
            "kind": "orientation",
            "components": ["x", "y", "z"],
            "reference_rpy": rpy,
        },
    }


def _guess(task):
    nlp = transcribe(task.problem, task.transcription)
    return nlp, nlp.split(rigid_guess(nlp, task.problem.seed))


@pytest.mark.parametrize("robot", ["ur5_static", "ur10_static"])
def test_start_and_end_are_static_equilibria_without_a_computed_rest(robot):
    task = ffplanner.load_task(ROOT / "robots" / robot / "task.yaml").override(tol=0)
    nlp, z = _guess(task)
    s = nlp.system
    zero = np.zeros(s.nv)
    for k in (0, nlp.N - 1):
        q = z["q"][k]
        tau = s.inverse_dynamics(q, zero, zero)  # gravity + spring at rest
        assert abs(tau[s.passive_v[0]]) < 1e-9  # the elbow's spring holds it [N m]
        # the deflection is gravity's (tens of mrad), not zero: the spring works
        assert abs(q[s.passive_v[0]] - 1.6) > 0.01
        assert np.abs(s.output(q) - nlp.y_des[k]).max() < 1e-10


def test_no_gravity_keeps_the_springs_at_rest(tmp_path):
    src = ROOT / "robots" / "ur5_static"
    system = yaml.safe_load((src / "system.yaml").read_text())
    system["gravity"] = [0.0, 0.0, 0.0]
    (tmp_path / "system.yaml").write_text(yaml.safe_dump(system))
    task = yaml.safe_load((src / "task.yaml").read_text())
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    nlp, z = _guess(ffplanner.load_task(tmp_path / "task.yaml").override(tol=0))
    assert np.abs(z["q"][:, nlp.system.passive_v[0]] - 1.6).max() < 1e-10


def _panda_pose_task(tmp_path: Path, rpy, start) -> ffplanner.Task:
    system = {
        "robot": "panda",
        "gravity": [0.0, 0.0, -9.81],
        "locked": {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
        "passive": {"panda_joint4": {"stiffness": 300.0, "damping": 2.0, "rest": -2.356}},
        "outputs": _pose_outputs("hand", "panda_hand_tcp", rpy),
    }
    task = {
        "system": "system.yaml",
        "horizon": {"pre": 0.1, "motion": 0.3, "post": 0.1, "nodes": 8},
        "paths": {
            "hand": {"type": "hold", "point": start},
            "hand_rot": {"type": "hold", "point": [0.0, 0.0, 0.0]},
        },
        "initial_guess": {"seed": READY},
    }
    (tmp_path / "system.yaml").write_text(yaml.safe_dump(system))
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    return ffplanner.load_task(tmp_path / "task.yaml").override(tol=0)


READY = {
    "panda_joint1": 0.0,
    "panda_joint2": -0.785,
    "panda_joint3": 0.0,
    "panda_joint4": -2.356,
    "panda_joint5": 0.0,
    "panda_joint6": 1.571,
    "panda_joint7": 0.785,
}


def _ready_pose(tmp_path):
    import pinocchio as pin

    task = _panda_pose_task(tmp_path, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    s = task.problem.system
    q = s.q_rest.copy()
    for j, v in READY.items():
        q[s.model.joints[s.model.getJointId(j)].idx_q] = v
    s.output(q)
    M = s.data.oMf[s.model.getFrameId("panda_hand_tcp")]
    return ([float(a) for a in pin.rpy.matrixToRpy(M.rotation)], [float(a) for a in M.translation])


def test_a_singular_output_choice_names_the_rank_loss(tmp_path):
    # joint 4 passive and the full pose at the ready pose: joints 1, 3, 5, 7 cannot
    # move the pose independently there (once reported as "out of reach")
    rpy, p = _ready_pose(tmp_path)
    task = _panda_pose_task(tmp_path, rpy, p)
    with pytest.raises(SingularOutputError) as exc:
        _guess(task)
    e = exc.value
    assert e.node == 0 and e.sigma_min < 1e-6 * e.sigma_max
    assert e.outputs and all(o.split(".")[0] in ("hand", "hand_rot") for o in e.outputs)
    assert any("panda_joint" in j for j in e.joints) and "loses rank" in str(e)
    # the rank is back around the ready pose (joints 1, 3 and 5 aligned there): a seed
    # away from it is the cure, which the message says
    assert e.held is None and "initial_guess.seed" in str(e)


def test_a_rank_loss_at_every_pose_is_named_as_the_output_choice(tmp_path):
    """Romeo's left arm with LElbowYaw held and the full pose of the wrist (every other
    joint locked; set up by scripts/arms.py as a user would): the six other joints cannot
    move the pose independently at any pose (smallest singular value at rounding level at
    the seed and at poses around it). The error says so and that another seed does not
    help. The Panda at its ready pose (above) and Baxter with its elbow e1 held lose rank
    at their seeds only (Baxter: 1e-4 of the largest singular value 0.1 rad away, 1e-3
    at 0.5 rad): the seed advice stays."""
    task = ffplanner.load_task(arm_task("romeo_shoulder", tmp_path, elastic="LElbowYaw"))
    with pytest.raises(SingularOutputError) as exc:
        _guess(task.override(tol=0))
    e = exc.value
    assert e.node == 0 and e.sigma_min < 1e-12 * e.sigma_max
    assert e.held == ["LElbowYaw"] and "another seed does not help" in str(e)


def test_an_unreachable_target_gives_the_distance_in_the_output_unit(tmp_path):
    (tmp_path / "r").mkdir()
    system = {
        "robot": "ur5",
        "passive": {"elbow_joint": {"stiffness": 300.0, "rest": 1.6}},
        "outputs": {"tool": {"frame": "tool0", "components": ["x", "y", "z"]}},
    }
    task = {
        "system": "system.yaml",
        "horizon": {"pre": 0.1, "motion": 0.3, "post": 0.1, "nodes": 8},
        "paths": {"tool": {"type": "hold", "point": [3.0, 0.0, 0.3]}},  # 3 m away
        "objective": [{"type": "control_effort", "weight": 1e-4}],
    }
    (tmp_path / "r" / "system.yaml").write_text(yaml.safe_dump(system))
    (tmp_path / "r" / "task.yaml").write_text(yaml.safe_dump(task))
    with pytest.raises(UnreachablePathError) as exc:
        _guess(ffplanner.load_task(tmp_path / "r" / "task.yaml").override(tol=0))
    assert exc.value.unit == "m" and exc.value.output == "tool" and exc.value.residual > 1.5
    assert exc.value.component == "x"


def test_an_unreachable_start_near_a_singular_pose_names_the_cause(tmp_path):
    """The xArm7 with joint 4 elastic and the full pose held, from a seed where the other
    six joints' output Jacobian is nearly singular (smallest singular value 4e-3 of
    1.9): the spring's sag under gravity at the start is out of their reach. The error
    says so (it used to advise moving the path, which starts at the seed's own pose)."""
    system = {
        "robot": "xarm7",
        "gravity": [0.0, 0.0, -9.81],
        "passive": {"joint4": {"stiffness": 450.0, "damping": 2.9, "rest": 1.0}},
        "outputs": _pose_outputs(
            "tool", "link_eef", [2.8638011391413993, -0.06304368865588861, 0.7480178257984895]
        ),
    }
    start = [0.37987703778841747, 0.30443688126305646, 0.27203355989586986]
    task = {
        "system": "system.yaml",
        "horizon": {"pre": 0.3, "motion": 1.0, "post": 0.3, "nodes": 64},
        "paths": {
            "tool": {"type": "line", "start": start, "end": [start[0], start[1], start[2] + 0.1]},
            "tool_rot": {"type": "hold", "point": [0.0, 0.0, 0.0]},
        },
        "objective": [{"type": "passive_motion", "joints": ["joint4"], "weight": 1.0}],
        "initial_guess": {
            "seed": {
                "joint1": 0.3,
                "joint2": 0.2,
                "joint3": 0.4,
                "joint4": 1.0,
                "joint5": -0.5,
                "joint6": 0.8,
                "joint7": 0.3,
            }
        },
    }
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "system.yaml").write_text(yaml.safe_dump(system))
    (tmp_path / "x" / "task.yaml").write_text(yaml.safe_dump(task))
    with pytest.raises(UnreachablePathError) as exc:
        _guess(ffplanner.load_task(tmp_path / "x" / "task.yaml").override(tol=0))
    assert exc.value.node == 0 and exc.value.hint is not None
    assert "nearly singular" in str(exc.value) and "static deflection" in str(exc.value)
    assert "move the path into the workspace" not in str(exc.value)


def test_rest_start_and_end_take_their_own_coordinates(tmp_path):
    """``rest: {start: all, end: passive}``: every velocity vanishes at the first node,
    only the elastic joints' at the last; ``coordinates`` stays the default of ``true``."""
    from ffplanner.problem.limits import Rest, parse_rest

    assert parse_rest({"start": "all", "end": "passive"}, None) == Rest(True, True, "all", "passive")
    assert parse_rest({"start": True, "end": "all", "coordinates": "passive"}, None) == Rest(
        True, True, "passive", "all"
    )
    assert parse_rest({"end": True, "coordinates": "passive"}, None) == Rest(False, True, "passive")
    task = ffplanner.load_task(ROOT / "robots" / "ur5_static" / "task.yaml").override(tol=0)
    nlp, z = _guess(task)
    rows = nlp.row
    assert rows["rest_start"].stop - rows["rest_start"].start == nlp.system.nv
    assert rows["rest_end"].stop - rows["rest_end"].start == len(nlp.system.passive_v)
    x = nlp.join(**z)
    x = x + 1e-3 * np.random.default_rng(4).standard_normal(x.size)
    c, zz = nlp.constraints(x), nlp.split(x)
    assert np.array_equal(c[rows["rest_start"]], zz["v"][0])
    assert np.array_equal(c[rows["rest_end"]], zz["v"][-1, nlp.system.passive_v])
    with pytest.raises(ffplanner.ConfigError, match="rest.end"):
        parse_rest({"end": "some"}, None)


@pytest.mark.slow
def test_ur5_static_plan_starts_and_ends_in_the_static_equilibrium():
    """The default plan of the gravity-loaded UR5 with an elastic elbow: converged, at rest
    in the guess's static equilibrium at the start and with the elbow at rest at the end,
    smooth controls, and weak PD on top keeps the tool within 1 mm, a tenth of PD alone."""
    task = ffplanner.load_task(ROOT / "robots" / "ur5_static" / "task.yaml")
    r = ffplanner.plan(task)
    assert r.converged, r.status
    _, z = _guess(task.override(tol=0))
    assert np.abs(r.q[0] - z["q"][0]).max() < 1e-3  # the pose the statics give [rad]
    assert np.abs(r.v[0]).max() < 1e-9 and np.abs(r.v[-1, task.problem.system.passive_v]).max() < 1e-9
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, ["tool", "tool_rot"])
