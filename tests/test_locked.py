"""Locked joints, the default of ``actuated`` and the counts checked up front."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

import ffplanner
from ffplanner.errors import ConfigError, CountError, UnknownNameError
from ffplanner.model.system import System
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import transcribe

FINGERS = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}
HAND = {"frame": "panda_hand_tcp", "components": ["x", "y", "z"]}


def _panda(tmp_path: Path, **extra) -> System:
    data = {
        "robot": "panda",
        "locked": dict(FINGERS),
        "passive": {"panda_joint3": {"stiffness": 300.0, "damping": 2.0, "rest": 0.6}},
        "outputs": {
            "hand": HAND,
            "left": {"frame": "panda_leftfinger", "components": ["y"], "relative_to": "panda_hand"},
            "right": {"frame": "panda_rightfinger", "components": ["y"], "relative_to": "panda_hand"},
        },
    }
    data.update(extra)
    return System.from_dict(data, tmp_path / "system.yaml")


def test_locked_joints_leave_the_model_at_their_value(tmp_path):
    s = _panda(tmp_path)
    assert (s.nq, s.nv) == (7, 7)
    assert "panda_finger_joint1" not in s.joint_names and s.locked == FINGERS
    # actuated omitted: every joint neither passive nor locked, in model order
    assert s.actuated == [
        "panda_joint1",
        "panda_joint2",
        "panda_joint4",
        "panda_joint5",
        "panda_joint6",
        "panda_joint7",
    ]
    # each finger sits at its own locked opening across the hand, in any pose
    q = s.q_rest.copy()
    q[:] = np.linspace(-0.5, 0.5, s.nq)
    y = s.output(q)
    assert y[3] == pytest.approx(0.03, abs=1e-12) and y[4] == pytest.approx(-0.01, abs=1e-12)


@pytest.mark.parametrize(
    ("locked", "field", "error"),
    [
        ({"panda_finger": 0.0}, "locked.panda_finger", UnknownNameError),
        ({"panda_finger_joint1": 0.5}, "locked.panda_finger_joint1", ConfigError),  # URDF limit
        ({"panda_finger_joint1": "open"}, "locked.panda_finger_joint1", ConfigError),
    ],
)
def test_bad_locked_entries_name_the_field(tmp_path, locked, field, error):
    with pytest.raises(error) as exc:
        _panda(tmp_path, locked=locked)
    assert exc.value.field == field and str(tmp_path / "system.yaml") in str(exc.value)


def test_locked_joint_cannot_be_actuated_or_passive(tmp_path):
    with pytest.raises(ConfigError, match="locked") as exc:
        _panda(tmp_path, actuated=["panda_joint1", "panda_finger_joint1"])
    assert exc.value.field == "actuated[1]"
    with pytest.raises(ConfigError, match="locked"):
        _panda(tmp_path, passive={"panda_finger_joint2": {"stiffness": 1.0}})


def _task(tmp_path: Path, objective: list, outputs: dict | None = None) -> ffplanner.Task:
    system = {
        "robot": "ur5",
        "gravity": [0.0, 0.0, -9.81],
        "passive": {"elbow_joint": {"stiffness": 300.0, "damping": 2.0, "rest": 1.6}},
        "outputs": outputs or {"tool": {"frame": "tool0", "components": ["x", "y", "z"]}},
    }
    ny = sum(len(o["components"]) for o in system["outputs"].values())
    start = [0.51753, 0.10915, 0.26075][:ny] if ny <= 3 else None
    task = {
        "system": "system.yaml",
        "horizon": {"pre": 0.1, "motion": 0.3, "post": 0.1, "nodes": 12},
        "paths": {
            "tool": {"type": "line", "start": start, "end": [start[0], start[1] + 0.02, start[2]][:ny]}
        },
        "objective": objective,
        "initial_guess": {
            "seed": {
                "shoulder_lift_joint": -1.3,
                "elbow_joint": 1.6,
                "wrist_1_joint": -1.25,
                "wrist_2_joint": -1.5708,
            }
        },
    }
    (tmp_path / "system.yaml").write_text(yaml.safe_dump(system))
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    return ffplanner.load_task(tmp_path / "task.yaml").override(tol=0)


def test_redundant_actuation_without_a_regularizing_term_names_the_counts(tmp_path):
    task = _task(tmp_path, [{"type": "passive_motion"}])
    nlp = transcribe(task.problem, task.transcription)
    with pytest.raises(CountError) as exc:
        rigid_guess(nlp, task.problem.seed)
    e = exc.value
    assert (e.actuators, e.outputs, e.closures, e.coordinates) == (5, 3, 0, 6)
    assert "control_effort" in e.fix and "5 actuators for 3 output components" in str(e)
    assert "{type: posture, weight: 1.0, reference: seed}" in e.fix


def test_redundant_actuation_with_an_effort_term_is_accepted(tmp_path):
    task = _task(tmp_path, [{"type": "passive_motion"}, {"type": "control_effort", "weight": 1e-4}])
    nlp = transcribe(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    assert np.isfinite(x).all()


def test_redundant_actuation_with_a_posture_term_from_yaml_is_accepted(tmp_path):
    """``posture`` in task.yaml: the weak pull toward the neutral pose regularizes the
    extra freedom of redundant actuation, as the count check's message suggests."""
    task = _task(tmp_path, [{"type": "passive_motion"}, {"type": "posture", "weight": 1e-3}])
    assert [type(o).__name__ for o in task.problem.objectives] == ["PassiveMotion", "Posture"]
    nlp = transcribe(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    assert np.isfinite(x).all()
    # a passive joint is not a posture joint: the loader names the term and the joint
    with pytest.raises(ConfigError, match=r"objective\[0\].*elbow_joint"):
        _task(tmp_path, [{"type": "posture", "joints": ["elbow_joint"]}])


def test_fewer_actuators_than_output_components_is_refused(tmp_path):
    outputs = {
        "tool": {"frame": "tool0", "components": ["x", "y", "z"]},
        "rot": {"frame": "tool0", "kind": "orientation", "components": ["x", "y", "z"]},
    }
    (tmp_path / "system.yaml").write_text(
        yaml.safe_dump({"robot": "ur5", "passive": {"elbow_joint": {"stiffness": 300.0}}, "outputs": outputs})
    )
    system = System.from_file(tmp_path / "system.yaml")
    from ffplanner.transcription.nlp import check_counts

    with pytest.raises(CountError) as exc:
        check_counts(system)
    assert (exc.value.actuators, exc.value.outputs) == (5, 6)
    assert "actuate 1 more joint" in exc.value.fix


def test_posture_reference_seed_takes_the_actuated_seed_joints(tmp_path):
    """``reference: seed`` pulls each actuated joint toward the initial-guess seed (the
    passive elbow in the seed is not a posture joint); joints the seed leaves out are
    pulled toward their neutral value. The objective measures from that reference."""
    task = _task(
        tmp_path,
        [{"type": "control_effort", "weight": 1e-4}, {"type": "posture", "weight": 2.0, "reference": "seed"}],
    )
    posture = task.problem.objectives[1]
    s = task.problem.system
    assert posture.references(s) == {
        "shoulder_lift_joint": -1.3,
        "wrist_1_joint": -1.25,
        "wrist_2_joint": -1.5708,
    }
    nlp = transcribe(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    z = nlp.split(x)
    ref = s.q_rest.copy()
    for j, val in posture.references(s).items():
        ref[s.model.joints[s.model.getJointId(j)].idx_q] = val
    act = np.asarray(s.actuated_v)
    w = np.append(nlp.hk, 0.0)
    expected = 2.0 * float(w @ np.sum((z["q"][:, act] - ref[act]) ** 2, axis=1)) + 1e-4 * float(
        w @ np.sum(z["u"] ** 2, axis=1)
    )
    assert nlp.objective(x, regularized=False) == pytest.approx(expected, rel=1e-12)
    # the gradient is the objective's: central differences along a random direction
    rng = np.random.default_rng(3)
    d = rng.standard_normal(len(x)) * 1e-3
    fd = (nlp.objective(x + d) - nlp.objective(x - d)) / 2
    assert nlp.objective_gradient(x) @ d == pytest.approx(fd, rel=1e-6)


def test_posture_reference_names_unknown_joints(tmp_path):
    with pytest.raises(ConfigError, match=r"objective\[0\].*posture joint 'elbow_joint'"):
        _task(tmp_path, [{"type": "posture", "reference": {"elbow_joint": 1.0}}])


def test_effort_alone_on_a_redundant_chain_warns_and_names_the_posture_term(tmp_path, caplog):
    task = _task(tmp_path, [{"type": "passive_motion"}, {"type": "control_effort", "weight": 1e-4}])
    nlp = transcribe(task.problem, task.transcription)
    with caplog.at_level("WARNING", logger="ffplanner.transcription.guess"):
        rigid_guess(nlp, task.problem.seed)
    assert "5 actuators for 3 output components" in caplog.text
    assert "reference: seed" in caplog.text
    caplog.clear()
    task = _task(tmp_path, [{"type": "control_effort"}, {"type": "posture", "reference": "seed"}])
    nlp = transcribe(task.problem, task.transcription)
    with caplog.at_level("WARNING", logger="ffplanner.transcription.guess"):
        rigid_guess(nlp, task.problem.seed)
    assert "redundant actuation" not in caplog.text
