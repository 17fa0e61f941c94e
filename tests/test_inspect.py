"""``ffplanner inspect``: joints, frames, masses and a system.yaml skeleton for any robot."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pinocchio as pin
import pytest
import yaml

from ffplanner.cli import main
from ffplanner.errors import UnknownNameError
from ffplanner.model import robots
from ffplanner.model.inspect import describe
from ffplanner.model.system import System

ROOT = Path(__file__).resolve().parents[1]


def _sample(k: int = 10) -> list[str]:
    """Every k-th robot of example-robot-data (a deterministic spread over all of them),
    plus the arms the docs use."""
    names = list(robots.available())
    return sorted(set(names[::k]) | {"ur5", "panda", "double_pendulum_continuous"})


@pytest.mark.parametrize("name", _sample())
def test_inspect_describes_a_sample_of_example_robot_data(name, tmp_path):
    t0 = time.perf_counter()
    d = describe(robot=name)
    model = pin.buildModelFromUrdf(str(robots.urdf_path(name)))
    assert (d["nq"], d["nv"]) == (model.nq, model.nv)
    assert [j["name"] for j in d["joints"]] == list(model.names)[1:]
    assert sum(j["nv"] for j in d["joints"]) == model.nv
    assert {f["name"] for f in d["frames"]} == {f.name for f in model.frames}
    assert d["total_mass"] == pytest.approx(sum(i.mass for i in model.inertias))
    # the skeleton is a system file the loader accepts, with an output on a real frame
    (tmp_path / "system.yaml").write_text(d["skeleton"])
    system = System.from_file(tmp_path / "system.yaml")
    assert system.outputs[0].frame in {f["name"] for f in d["frames"]}
    assert system.nu + len(system.passive) == system.nv  # actuated by default
    assert time.perf_counter() - t0 < 10.0


def test_inspect_robot_panda_lists_joints_and_frames(capsys):
    assert main(["inspect", "--robot", "panda"]) == 0
    out = capsys.readouterr().out
    for j in [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1"]:
        assert f"  {j} " in out
    assert "panda_hand_tcp" in out and "prismatic" in out and "system.yaml skeleton" in out


def test_inspect_json_of_a_system_file_has_roles_and_counts(capsys):
    assert main(["inspect", str(ROOT / "robots" / "panda_redundant" / "system.yaml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    roles = {j["name"]: j["role"] for j in d["joints"]}
    assert roles["panda_joint3"] == "passive" and roles["panda_finger_joint1"] == "locked"
    assert d["counts"] == {"actuators": 6, "output_components": 3, "closure_rows": 0, "coordinates": 7}
    # joint 4's URDF range excludes 0: the limits come through
    j4 = next(j for j in d["joints"] if j["name"] == "panda_joint4")
    assert j4["limits"]["upper"][0] < 0 and j4["axis"] == [0.0, 0.0, 1.0]
    assert yaml.safe_load(d["skeleton"])["outputs"]


def test_inspect_errors(capsys, tmp_path):
    with pytest.raises(UnknownNameError):
        describe(robot="no_such_robot")
    assert main(["inspect"]) == 2
    assert main(["inspect", str(tmp_path / "missing.urdf")]) == 2
    assert "no such file" in capsys.readouterr().err
