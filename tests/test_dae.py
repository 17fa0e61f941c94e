"""DAE systems (issue 3): loop closures with multipliers, the absolute-coordinate
formulation generated from the URDF, and their agreement with minimal coordinates."""

import shutil

import numpy as np
import pytest
from factories import ROOT, given_grid_task, serial_task

import ffplanner
from ffplanner.cli import main
from ffplanner.errors import AssemblyError, ConfigError
from ffplanner.model.absolute import AbsoluteSystem
from ffplanner.planner import formulate

FOURBAR = ROOT / "robots" / "fourbar"


def _fd(fun, x, eps=1e-6):
    cols = []
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = eps
        cols.append((np.ravel(fun(x + e)) - np.ravel(fun(x - e))) / (2 * eps))
    return np.array(cols).T


def _systems():
    fb = ffplanner.System.from_file(FOURBAR / "system.yaml")
    serial = ffplanner.System.from_file(ROOT / "robots" / "serial_cart" / "system.yaml")
    return {"fourbar": fb, "fourbar_abs": AbsoluteSystem(fb), "serial_abs": AbsoluteSystem(serial)}


@pytest.mark.parametrize("name", ["fourbar", "fourbar_abs", "serial_abs"])
@pytest.mark.parametrize("seed", [0, 1])
def test_closure_derivatives(name, seed):
    s = _systems()[name]
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, s.nq)
    phi, B = s.closure(q)
    assert phi.shape == (s.nlam,) and B.shape == (s.nlam, s.nv)
    assert np.allclose(B, _fd(lambda z: s.closure(z)[0], q), atol=1e-7)
    lam = rng.normal(size=s.nlam)
    H = s.closure_force_derivative(q, lam)
    assert np.allclose(H, _fd(lambda z: s.closure(z)[1].T @ lam, q), atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1])
def test_absolute_outputs_and_dynamics_derivatives(seed):
    s = _systems()["serial_abs"]
    rng = np.random.default_rng(seed)
    q, v, qdd, u = (
        rng.normal(size=s.nq),
        rng.normal(size=s.nv),
        rng.normal(size=s.nv),
        rng.normal(size=s.nu),
    )
    y, J = s.output_and_jacobian(q)
    assert np.allclose(J, _fd(s.output, q), atol=1e-7)
    w = rng.normal(size=s.ny)
    assert np.allclose(s.output_hessian(q, w), _fd(lambda z: s.output_jacobian(z).T @ w, q), atol=1e-6)
    dq, dv, M = s.dynamics_derivatives(q, v, qdd)
    assert np.allclose(dq, _fd(lambda z: s.dynamics(z, v, qdd, u), q), atol=1e-7)
    assert np.allclose(dv, _fd(lambda z: s.dynamics(q, z, qdd, u), v), atol=1e-7)
    assert np.allclose(M, _fd(lambda z: s.dynamics(q, v, z, u), qdd), atol=1e-7)


def test_absolute_map_is_consistent():
    """Minimal configurations map onto the constraint manifold with the same outputs."""
    serial = ffplanner.System.from_file(ROOT / "robots" / "serial_cart" / "system.yaml")
    a = AbsoluteSystem(serial)
    assert (a.nq, a.nlam) == (16, 12)  # 4 joint + 12 body coordinates; r − m − s = 1
    for seed in range(3):
        qm = np.random.default_rng(seed).normal(size=4)
        q = a.from_minimal(qm)
        assert np.abs(a.closure(q)[0]).max() < 1e-12
        assert np.allclose(a.output(q), serial.output(qm), atol=1e-12)
        assert np.allclose(q[:4], qm)


def test_nlp_jacobian_with_closures():
    task = given_grid_task(FOURBAR / "task.yaml").override(nodes=5)
    for prob in (task.problem, formulate(task.problem, "absolute")):
        nlp = ffplanner.build(prob, task.transcription)
        from ffplanner.transcription.guess import rigid_guess

        x = rigid_guess(nlp, prob.seed) + 0.01 * np.random.default_rng(3).normal(size=nlp.n_store)
        _, J = nlp.constraints_and_jacobian(x)
        assert np.allclose(J.toarray(), _fd(nlp.constraints, x), atol=1e-6)
        assert "clos" in nlp.row and nlp.m == prob.system.nlam


@pytest.fixture(scope="module")
def serial_absolute():
    return ffplanner.plan(serial_task(formulation="absolute"))


def test_serial_absolute_formulation(serial_absolute, serial_result):
    """Paper §3.1.2: J = 0.01547 (absolute) vs 0.01560 (minimal), 4 iterations."""
    r = serial_absolute
    assert r.converged and r.iterations <= 8
    assert r.objective == pytest.approx(serial_result.objective, rel=0.01)
    assert r.residuals["max_constraint_violation"] <= 1e-10
    assert r.residuals["max_servo_error"] <= 1e-10
    assert r.info.formulation == "absolute" and r.lam.shape[1] == 12
    # u(t) within 2 % relative L2 per actuator (the discretizations differ at O(h²))
    for i in range(3):
        rel = np.linalg.norm(r.u[:, i] - serial_result.u[:, i]) / np.linalg.norm(serial_result.u[:, i])
        assert rel < 0.02, (i, rel)
    # the joint coordinates are the minimal ones: β agrees too
    assert np.max(np.abs(r.q[:, 3] - serial_result.q[:, 3])) < 0.01


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_fourbar_both_formulations_agree():
    task = given_grid_task(FOURBAR / "task.yaml")
    rm = ffplanner.plan(task)
    ra = ffplanner.plan(task.override(formulation="absolute"))
    assert rm.converged and ra.converged
    assert rm.residuals["max_constraint_violation"] <= 1e-10
    assert ra.residuals["max_constraint_violation"] <= 1e-10
    rel = np.linalg.norm(rm.u - ra.u) / np.linalg.norm(rm.u)
    assert rel < 1e-3, rel
    assert ra.objective == pytest.approx(rm.objective, rel=1e-3)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_fourbar_stabilized_both_formulations_agree():
    """With the stabilized servo constraints both formulations reach the same J to 1e-6
    (measured 1.0e-6; 4.5e-5 without): the index-3 error differs between coordinates."""
    task = given_grid_task(FOURBAR / "task.yaml").override(stabilized=True)
    rm = ffplanner.plan(task)
    ra = ffplanner.plan(task.override(formulation="absolute"))
    assert rm.converged and ra.converged
    assert ra.objective == pytest.approx(rm.objective, rel=1e-5)
    assert np.linalg.norm(rm.u - ra.u) / np.linalg.norm(rm.u) < 2e-3  # measured 8.8e-4


# ------------------------------------------------------------------ bad input
@pytest.fixture()
def fourbar(tmp_path):
    d = tmp_path / "fourbar"
    shutil.copytree(FOURBAR, d)
    return d


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def _plan(capsys, task, out):
    code = main(["plan", "--tol", "0", str(task), "--out", str(out), "--no-plots", "--no-playback"])
    return code, capsys.readouterr().err


def test_closure_frame_unknown(fourbar, tmp_path, capsys):
    _edit(fourbar / "system.yaml", "[coupler_end, rocker_end]", "[coupler_end, rocker_tip]")
    code, err = _plan(capsys, fourbar / "task.yaml", tmp_path / "run")
    assert code == 2 and "unknown frame 'rocker_tip'" in err and "closures[0].frames[1]" in err
    assert not (tmp_path / "run").exists()


def test_redundant_closure(fourbar, tmp_path, capsys):
    _edit(
        fourbar / "system.yaml",
        "type: planar_point}",
        "type: planar_point}\n  - {name: again, frames: [rocker_end, coupler_end], type: planar_point}",
    )
    code, err = _plan(capsys, fourbar / "task.yaml", tmp_path / "run")
    assert code == 2 and "loop closure 'again' is redundant" in err
    assert not (tmp_path / "run").exists()


def test_inconsistent_closure(fourbar, tmp_path, capsys):
    """Frames that cannot meet: the assembly fails and says by how much."""
    _edit(fourbar / "robot.urdf", '<origin xyz="0.8 0 0"/></joint>', '<origin xyz="3.0 0 0"/></joint>')
    code, err = _plan(capsys, fourbar / "task.yaml", tmp_path / "run")
    assert code == 2 and "loop closure 'loop' cannot be assembled" in err and "residual of" in err


def test_over_constrained(fourbar, tmp_path, capsys):
    """Outputs + closures more than the coordinates: r − m − s < 0."""
    _edit(
        fourbar / "system.yaml",
        "components: [x]}",
        "components: [x, y]}\n  second: {frame: rocker_end, components: [x]}",
    )
    _edit(
        fourbar / "task.yaml",
        "point: {type: line, start: [0.38], end: [0.53]}",
        "point: {type: hold, point: [0.38, 0.5]}\n  second: {type: hold, point: [0.3]}",
    )
    code, err = _plan(capsys, fourbar / "task.yaml", tmp_path / "run")
    assert code == 2 and "over-constrain" in err and "= -2 < 0" in err


def test_absolute_needs_plane(tmp_path):
    serial = ffplanner.System.from_file(ROOT / "robots" / "serial_cart" / "system.yaml")
    serial.plane = None
    with pytest.raises(ConfigError, match="plane"):
        AbsoluteSystem(serial)


def test_assembly_error_type():
    assert issubclass(AssemblyError, ffplanner.FFPlannerError)


@pytest.mark.parametrize("kind", ["point", "weld", "planar_point"])
def test_closure_kinds_derivatives(kind):
    """3-D point and 6-D weld closures: B and ∂(Bᵀλ)/∂q against finite differences."""
    from ffplanner.model.closures import make_closure

    base = ffplanner.System.from_file(ROOT / "robots" / "serial_cart" / "system.yaml")
    c = make_closure("c", base.model, "tip", "arm1", kind, "xy")
    s = ffplanner.System(
        base.model,
        base.actuated,
        base.passive,
        base.outputs[:1],
        gravity=np.zeros(3),
        plane="xy",
        closures=[c],
    )
    assert s.nlam == {"point": 3, "weld": 6, "planar_point": 2}[kind]
    rng = np.random.default_rng(11)
    q = rng.uniform(-1, 1, s.nq)
    phi, B = s.closure(q)
    assert np.allclose(B, _fd(lambda z: s.closure(z)[0], q), atol=1e-7)
    lam = rng.normal(size=s.nlam)
    H = s.closure_force_derivative(q, lam)
    assert np.allclose(H, _fd(lambda z: s.closure(z)[1].T @ lam, q), atol=1e-5)
    # Ḃv (the guess, the replay and the servo IVP share it) is Φ's second time
    # derivative along q(t) = q + t v, where q̈ = 0
    from ffplanner.model.closures import velocity_drift

    v = rng.normal(size=s.nv)
    h = 1e-4
    phi_dd = (s.closure(q + h * v)[0] - 2 * phi + s.closure(q - h * v)[0]) / h**2
    assert np.allclose(velocity_drift(s, q, v), phi_dd, atol=1e-5 * max(1.0, np.abs(phi_dd).max()))


def test_viewer_places_absolute_bodies_like_minimal_kinematics(serial_absolute):
    """The playback of an absolute-coordinate run (bodies from their COM poses) puts every
    joint frame where forward kinematics of the joint coordinates puts it."""
    import pinocchio as pin

    from ffplanner.viz.run_model import joint_placements

    r = serial_absolute
    model = pin.buildModelFromUrdf(r.info.urdf)
    data = model.createData()
    P = joint_placements(r, model)
    for k in (0, 40, 77, len(r.t) - 1):
        pin.forwardKinematics(model, data, r.q[k, : model.nq])
        for j in range(1, model.njoints):
            assert np.allclose(P[k, j], data.oMi[j].homogeneous, atol=1e-9), (k, j)
