"""Arms of example-robot-data nobody prepared for: names shared by a link and a joint,
and default plans of unseen arms with an elastic joint under gravity (docs/any-urdf.md)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner.model import robots
from ffplanner.model.load import load_system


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
