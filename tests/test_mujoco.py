"""The MuJoCo replay: MuJoCo's model equals Pinocchio's, and it confirms the feed-forward."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from factories import ROOT, SERIAL_SYSTEM, serial_task

import ffplanner
from ffplanner.analysis.mujoco_replay import MujocoOptions, compile_model, mujoco_replay
from ffplanner.cli import main

KINOVA_SYSTEM = ROOT / "robots" / "kinova_elastic" / "system.yaml"
UR5_SYSTEM = ROOT / "robots" / "ur5_elastic" / "system.yaml"
FOURBAR_TASK = ROOT / "robots" / "fourbar" / "task.yaml"


def _pin_state(system, model, qpos, qvel):
    """Pinocchio's (q, v) of a MuJoCo state, written here independently of the module."""
    q, v = pin.neutral(system.model), np.zeros(system.nv)
    for i in range(model.njnt):
        jm = system.model.joints[system.model.getJointId(model.joint(i).name)]
        a, d = model.jnt_qposadr[i], model.jnt_dofadr[i]
        if jm.nq == 1:
            q[jm.idx_q] = qpos[a]
        else:
            q[jm.idx_q : jm.idx_q + 2] = np.cos(qpos[a]), np.sin(qpos[a])
        v[jm.idx_v] = qvel[d]
    return q, v


@pytest.mark.parametrize(
    "system_file", [SERIAL_SYSTEM, KINOVA_SYSTEM, UR5_SYSTEM], ids=["serial", "kinova", "ur5"]
)
def test_mujoco_model_equals_pinocchio(system_file):
    """Inertias (body masses, mass matrix), gravity, springs at their rest angle, dampers."""
    system = ffplanner.System.from_file(system_file)
    model, names = compile_model(system)
    assert sorted(names) == sorted(system.joint_names)
    # no joint limits, no force clamp from the URDF's effort limits (the UR5's wrists: 28 N m)
    assert not model.jnt_limited.any() and not model.jnt_actfrclimited.any()
    # Pinocchio lumps the links on fixed joints into their moving parent; MuJoCo keeps
    # them as bodies welded to it: compare the mass per moving body
    lumped = np.zeros(model.nbody)
    np.add.at(lumped, model.body_weldid, model.body_mass)
    for i in range(model.njnt):
        j = system.model.getJointId(model.joint(i).name)
        assert lumped[model.jnt_bodyid[i]] == pytest.approx(system.model.inertias[j].mass, rel=1e-12)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for _ in range(3):
        data.qpos[:] = rng.uniform(-2, 2, model.nq)
        data.qvel[:] = rng.uniform(-1, 1, model.nv)
        mujoco.mj_forward(model, data)
        q, v = _pin_state(system, model, data.qpos, data.qvel)
        order = [
            system.model.joints[system.model.getJointId(model.joint(i).name)].idx_v for i in range(model.njnt)
        ]
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        Mp = pin.crba(system.model, system.data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M, Mp[np.ix_(order, order)], atol=1e-10 * np.abs(Mp).max())
        # bias (Coriolis + gravity) and the passive forces: −K (q − rest) − D v
        h = pin.rnea(system.model, system.data, q, v, np.zeros(system.nv))
        np.testing.assert_allclose(data.qfrc_bias, h[order], atol=1e-9 * (1 + np.abs(h).max()))
        passive = -system.K * system.elastic_displacement(q) - system.D * v
        np.testing.assert_allclose(data.qfrc_passive, passive[order], atol=1e-9)
    assert (
        np.any(system.K)
        and np.any(system.q_rest != pin.neutral(system.model))
        or system_file == SERIAL_SYSTEM
    )


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    result = ffplanner.plan(serial_task(nodes=200))
    out = tmp_path_factory.mktemp("mujoco") / "serial200"
    ffplanner.write_run(result, out)
    return out


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_serial_mujoco_agrees_with_own_replay(serial_run):
    task = str(ROOT / "robots" / "serial_cart" / "task.yaml")
    assert main(["replay", str(serial_run), "--task", task, "--no-plot", "--quiet"]) == 0
    assert (
        main(["replay", str(serial_run), "--task", task, "--engine", "mujoco", "--no-plot", "--quiet"]) == 0
    )
    own = json.loads((serial_run / "replay.json").read_text())["feedforward"]
    mj = json.loads((serial_run / "replay_mujoco.json").read_text())["feedforward"]
    assert set(own) - {"open_loop", "nfev"} <= set(mj)  # the structure of replay.json
    tip_own, tip_mj = own["outputs"]["tip"]["max"], mj["outputs"]["tip"]["max"]
    assert tip_mj < 5e-3
    assert 0.5 < tip_mj / tip_own < 2.0
    assert len(mj["series"]["t"]) == len(own["series"]["t"])
    assert mj["options"]["engine"] == "mujoco"


def test_fourbar_closure_as_equality(tmp_path):
    """A closed chain: the closure is an equality constraint; the loop stays closed."""
    task = ffplanner.load_task(FOURBAR_TASK).override(tol=0, nodes=30)
    result = ffplanner.plan(task)
    assert result.converged
    r = mujoco_replay(result, task.problem.system, MujocoOptions(timestep=2e-4))
    assert r.stats["max_closure_violation"] < 1e-4
    own = ffplanner.analysis.replay.replay(result, task.problem.system)
    assert r.max_deviation("point") == pytest.approx(own.max_deviation("point"), rel=0.1)


def test_mujoco_bad_input(serial_run, capsys):
    task = str(ROOT / "robots" / "serial_cart" / "task.yaml")
    assert main(["replay", str(serial_run), "--task", task, "--engine", "mujoco", "--lqr"]) == 2
    assert "--lqr" in capsys.readouterr().err
    assert main(["replay", str(serial_run), "--task", task, "--engine", "mujoco", "--timestep", "0"]) == 2
    assert "timestep" in capsys.readouterr().err
    with pytest.raises(ffplanner.FFPlannerError):
        MujocoOptions(kp=-1.0)
