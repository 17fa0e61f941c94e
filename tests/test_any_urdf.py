"""Robots by name from example-robot-data, system overlays with passive elastic joints,
orientation outputs (log of the rotation error) and the UR5 elastic-elbow task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from factories import assert_pd_bars, given_grid_task, midpoint_zigzag

from ffplanner.errors import ConfigError, UnknownNameError
from ffplanner.model import robots
from ffplanner.model.load import load_system
from ffplanner.model.system import System
from ffplanner.planner import plan

ROOT = Path(__file__).resolve().parents[1]
UR5 = ROOT / "robots" / "ur5_elastic"


@pytest.fixture(scope="module")
def ur5():
    return System.from_file(UR5 / "system.yaml")


def test_names_and_paths():
    names = robots.available()
    for n in ("ur5", "panda", "double_pendulum", "double_pendulum_continuous"):
        assert n in names and names[n].is_file() and names[n].suffix == ".urdf"
    assert robots.urdf_path("ur5").name == "ur5_robot.urdf"


def test_unknown_robot_lists_available():
    with pytest.raises(UnknownNameError) as err:
        robots.urdf_path("ur55")
    msg = str(err.value)
    assert "ur55" in msg and "ur5" in msg and "panda" in msg


def test_meshes_resolve_with_package_dirs(ur5):
    geom = pin.buildGeomFromUrdf(ur5.model, ur5.urdf, pin.VISUAL, package_dirs=ur5.package_dirs)
    assert geom.ngeoms > 0
    assert all(Path(g.meshPath).is_file() for g in geom.geometryObjects)


def test_overlay(ur5):
    assert ur5.nu == 5 and ur5.ny == 5 and [p.name for p in ur5.passive] == ["elbow_joint"]
    assert np.allclose(ur5.model.gravity.linear, [0, 0, -9.81])
    assert ur5.K[ur5.passive_v[0]] == 300.0


def _overlay(tmp_path, text: str) -> Path:
    p = tmp_path / "system.yaml"
    p.write_text(text)
    return p


BASE = """robot: ur5
actuated: [shoulder_pan_joint, shoulder_lift_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
passive: {elbow_joint: {stiffness: 300.0}}
outputs: {tool: {frame: tool0, components: [x, y, z]}}
"""


@pytest.mark.parametrize(
    "old, new, exc, words",
    [
        ("robot: ur5", "robot: ur55", UnknownNameError, ["robot", "ur55", "panda", "field 'robot'"]),
        (
            "passive: {elbow_joint:",
            "passive: {elbow:",
            UnknownNameError,
            ["joint", "elbow", "elbow_joint", "passive.elbow"],
        ),
        ("frame: tool0", "frame: tool9", UnknownNameError, ["frame", "tool9", "tool0"]),
        ("robot: ur5", "robot: ur5\nurdf: x.urdf", ConfigError, ["robot", "either"]),
        ("components: [x, y, z]}", "components: [x], kind: angle}", ConfigError, ["kind", "orientation"]),
    ],
)
def test_bad_overlays(tmp_path, old, new, exc, words):
    p = _overlay(tmp_path, BASE.replace(old, new))
    with pytest.raises(exc) as err:
        System.from_file(p)
    msg = str(err.value)
    assert str(p) in msg
    for w in words:
        assert w in msg


def _random_q(system, rng, scale: float = 2.5):
    """A seeded random configuration on the manifold (pin.randomConfiguration draws from
    Pinocchio's own global generator, which depends on the test order)."""
    return pin.integrate(system.model, pin.neutral(system.model), rng.uniform(-scale, scale, system.nv))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_orientation_jacobian_fd(ur5, seed):
    rng = np.random.default_rng(seed)
    q = _random_q(ur5, rng)
    y, J = ur5.output_and_jacobian(q)
    eps = 1e-6
    Jfd = np.empty_like(J)
    for j in range(ur5.nv):
        e = np.zeros(ur5.nv)
        e[j] = eps
        Jfd[:, j] = (
            ur5.output(pin.integrate(ur5.model, q, e)) - ur5.output(pin.integrate(ur5.model, q, -e))
        ) / (2 * eps)
    assert np.allclose(J, Jfd, atol=1e-7)
    assert np.allclose(ur5.output(q), y)
    # the orientation rows are log3(R_ref^T R) components (y, z)
    R = ur5.data.oMf[ur5.outputs[1].frame_id].rotation
    assert np.allclose(y[3:], pin.log3(ur5.outputs[1].reference_matrix.T @ R)[[1, 2]])


@pytest.mark.parametrize("seed", [3, 4])
def test_output_hessian_and_drift_fd(ur5, seed):
    rng = np.random.default_rng(seed)
    q = _random_q(ur5, rng)
    w = rng.standard_normal(ur5.ny)
    H = ur5.output_hessian(q, w)
    eps = 1e-5
    Hfd = np.empty_like(H)
    for j in range(ur5.nv):
        e = np.zeros(ur5.nv)
        e[j] = eps
        Hfd[:, j] = (
            w @ ur5.output_jacobian(pin.integrate(ur5.model, q, e))
            - w @ ur5.output_jacobian(pin.integrate(ur5.model, q, -e))
        ) / (2 * eps)
    assert np.allclose(H, 0.5 * (Hfd + Hfd.T), atol=1e-6)
    v = rng.standard_normal(ur5.nv)
    drift = ur5.frame_velocity_drift(q, v)
    h = 1e-3  # log3 is accurate to ~1e-12 only: a smaller h loses to rounding (measured)
    fd = (ur5.output(q + h * v) - 2 * ur5.output(q) + ur5.output(q - h * v)) / h**2
    assert np.allclose(drift, fd, atol=1e-6)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_ur5_elastic_line_converges():
    task = given_grid_task(UR5 / "task.yaml").override(nodes=40)
    r = plan(task)
    assert r.converged, r.status
    assert r.residuals["max_servo_error"] <= 1e-9
    assert r.info.urdf.endswith("ur5_robot.urdf")
    assert r.info.package_dirs == robots.package_dirs()
    # the tool moved 0.2 m along y while the elbow deflected
    assert r.y_des[-1, 1] - r.y_des[0, 1] == pytest.approx(0.2)
    assert np.ptp(r.beta) > 1e-3
    zd = r.info.zero_dynamics
    assert zd is not None and zd["suggested_pre"] > 0


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_ur5_urdf_effort_limits_active():
    """URDF effort limits (150 N m shoulders, 28 N m wrists) below the free solution's
    peaks (at the last node, where the inverse has freedom): converges, all bounds hold
    to 1e-9, J goes up. Without the acceleration regularization: it gives the free end
    state curvature and takes those peaks away (max |u| 29 N m), so the limits would not
    be active."""
    from dataclasses import replace

    from ffplanner.problem.limits import Limits

    task = given_grid_task(UR5 / "task.yaml").override(nodes=40)
    task = replace(task, transcription=replace(task.transcription, acceleration_regularization=0.0))
    free = plan(task)
    eff = np.array([150.0, 150.0, 28.0, 28.0, 28.0])
    assert np.any(np.abs(free.u).max(axis=0) > eff)
    r = plan(replace(task, problem=replace(task.problem, limits=Limits(from_urdf=("effort",)))))
    assert r.converged, r.status
    over = np.abs(r.u) - eff
    assert over.max() <= 1e-9 and r.residuals["max_bound_violation"] <= 1e-9
    assert np.isclose(np.abs(r.u).max(axis=0), eff, atol=1e-6).any()  # active
    assert r.objective > free.objective
    assert r.residuals["max_servo_error"] <= 1e-9


ANY = [
    ("ur5", "elbow_joint", "tool0"),
    ("panda", "panda_joint4", "panda_hand"),
    ("double_pendulum_continuous", "joint2", "link2"),  # nq = 4, nv = 2
]


@pytest.mark.parametrize("name, passive, frame", ANY)
def test_any_robot_derivatives_on_manifold(name, passive, frame):
    """Robots nobody prepared: one passive elastic joint, position + orientation output;
    dynamics and output derivatives match central differences (perturbing q with
    pin.integrate) at seeded random states."""
    s = load_system(
        name,
        {passive: {"stiffness": 80.0, "damping": 0.5, "rest": 0.3}},
        {
            "p": {"frame": frame, "components": ["x", "z"]},
            "r": {
                "frame": frame,
                "kind": "orientation",
                "components": ["x", "y", "z"],
                "reference_rpy": [0.1, -0.2, 0.3],
            },
        },
    )
    assert s.passive[0].name == passive and s.nu == s.nv - 1
    rng = np.random.default_rng(11)
    q = _random_q(s, rng, 2.0)
    v, a, u = (rng.standard_normal(s.nv), rng.standard_normal(s.nv), rng.standard_normal(s.nu))
    dq, dv, M = s.dynamics_derivatives(q, v, a)
    _, J = s.output_and_jacobian(q)
    eps = 1e-6
    for j in range(s.nv):
        e = np.zeros(s.nv)
        e[j] = eps
        qp, qm = pin.integrate(s.model, q, e), pin.integrate(s.model, q, -e)
        fq = (s.dynamics(qp, v, a, u) - s.dynamics(qm, v, a, u)) / (2 * eps)
        fv = (s.dynamics(q, v + e, a, u) - s.dynamics(q, v - e, a, u)) / (2 * eps)
        fa = (s.dynamics(q, v, a + e, u) - s.dynamics(q, v, a - e, u)) / (2 * eps)
        fy = (s.output(qp) - s.output(qm)) / (2 * eps)
        scale = max(1.0, float(np.abs(fq).max()))
        assert np.allclose(dq[:, j], fq, atol=1e-6 * scale)
        assert np.allclose(dv[:, j], fv, atol=1e-6 * scale)
        assert np.allclose(M[:, j], fa, atol=1e-6 * scale)
        assert np.allclose(J[:, j], fy, atol=1e-7)


@pytest.fixture(scope="module")
def ur5_rel():
    return load_system(
        "ur5",
        {"elbow_joint": {"stiffness": 300.0}},
        {
            "p": {"frame": "tool0", "components": ["x", "y", "z"], "relative_to": "forearm_link"},
            "r": {
                "frame": "tool0",
                "kind": "orientation",
                "components": ["x", "y", "z"],
                "relative_to": "upper_arm_link",
                "reference_rpy": [0.2, 0.1, -0.3],
            },
        },
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_relative_outputs_fd(ur5_rel, seed):
    s = ur5_rel
    rng = np.random.default_rng(seed)
    q = _random_q(s, rng)
    y, J = s.output_and_jacobian(q)
    Mr = s.data.oMf[s.model.getFrameId("forearm_link")]
    Mf = s.data.oMf[s.model.getFrameId("tool0")]
    assert np.allclose(y[:3], Mr.actInv(Mf).translation)
    Ru = s.data.oMf[s.model.getFrameId("upper_arm_link")].rotation
    assert np.allclose(y[3:], pin.log3(s.outputs[1].reference_matrix.T @ Ru.T @ Mf.rotation))
    eps = 1e-6
    w = rng.standard_normal(s.ny)
    H = s.output_hessian(q, w)
    for j in range(s.nv):
        e = np.zeros(s.nv)
        e[j] = eps
        qp, qm = pin.integrate(s.model, q, e), pin.integrate(s.model, q, -e)
        assert np.allclose(J[:, j], (s.output(qp) - s.output(qm)) / (2 * eps), atol=1e-7)
        hj = (w @ s.output_jacobian(qp) - w @ s.output_jacobian(qm)) / (2 * eps)
        assert np.allclose(H[:, j], hj, atol=1e-5)
    v = rng.standard_normal(s.nv)
    h = 1e-3
    fd = (s.output(q + h * v) - 2 * s.output(q) + s.output(q - h * v)) / h**2
    assert np.allclose(s.frame_velocity_drift(q, v), fd, atol=1e-5)


def test_relative_to_unknown_frame(tmp_path):
    p = _overlay(
        tmp_path, BASE.replace("components: [x, y, z]}", "components: [x, y, z], relative_to: nowhere}")
    )
    with pytest.raises(UnknownNameError, match="nowhere"):
        System.from_file(p)


def test_bad_base(tmp_path):
    p = _overlay(tmp_path, BASE + "base: wobbly\n")
    with pytest.raises(ConfigError, match="free-flyer"):
        System.from_file(p)
    p = _overlay(
        tmp_path,
        BASE.replace("actuated: [", "actuated: [elbow_joint, ").replace(
            "passive: {elbow_joint: {stiffness: 300.0}}", "passive: {base: {rest: 0.5}}"
        )
        + "base: free-flyer\n",
    )
    with pytest.raises(ConfigError, match="passive.base.rest"):
        System.from_file(p)


@pytest.mark.slow
def test_redundant_panda_meets_the_bars_with_default_settings():
    """Six actuators for a 3-D tool position (joint 3 elastic, gravity): with the default
    refinement the plan converges, its controls are smooth and weak PD on top of the
    feed-forward keeps the tool within 1 mm, a tenth of what PD alone achieves."""
    from ffplanner.problem.task import load_task

    task = load_task(ROOT / "robots" / "panda_redundant" / "task.yaml")
    r = plan(task)
    assert r.converged, r.status
    assert r.accuracy.estimated_output_error["hand"] <= 1e-4
    assert np.all(midpoint_zigzag(r.u) <= 0.15), midpoint_zigzag(r.u)
    assert_pd_bars(r, task, ["hand"])


def test_a_packaged_urdfs_warnings_are_given_once_per_process(monkeypatch, caplog):
    """The SO-101 of example-robot-data has links with a zero inertia: a warning (it is
    package data), and only once when a script loads the robot again."""
    import logging

    from ffplanner.model import model_check
    from ffplanner.model.load import load_system

    monkeypatch.setattr(model_check, "_WARNED", set())
    out = {"tool": {"frame": "gripper_frame_link", "components": ["x", "y", "z"]}}
    with caplog.at_level(logging.WARNING, logger="ffplanner.model.model_check"):
        for _ in range(2):
            load_system("so101", {"elbow_flex": {"stiffness": 10.0}}, out, locked={"gripper": 0.0})
    hits = [r.getMessage() for r in caplog.records if "gripper_frame_link" in r.getMessage()]
    assert len(hits) >= 1 and len(hits) == len(set(hits)), hits
