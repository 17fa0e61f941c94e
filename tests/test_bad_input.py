"""Bad input: one clear error naming the file/field, a non-zero exit, nothing written."""

import shutil
from pathlib import Path

import pytest
from factories import SERIAL_DIR

from ffplanner.cli import main


@pytest.fixture()
def robot(tmp_path) -> Path:
    """A private copy of the serial robot folder to corrupt."""
    d = tmp_path / "robot"
    shutil.copytree(SERIAL_DIR, d)
    return d


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))


def _plan(capsys, task: Path, out: Path, *extra: str) -> tuple[int, str]:
    code = main(["plan", "--tol", "0", str(task), "--out", str(out), "--no-plots", "--no-playback", *extra])
    cap = capsys.readouterr()
    return code, cap.err


CASES = [
    # (file, old, new, expected words in the message)
    ("system.yaml", "urdf: robot.urdf", "urdf: missing.urdf", ["missing.urdf", "not found", "urdf"]),
    (
        "system.yaml",
        "[cart_x, joint1, joint2]",
        "[cart_x, joint1, elbow]",
        ["unknown joint 'elbow'", "actuated[2]", "joint1, joint2, joint3"],
    ),
    ("system.yaml", "joint3: {", "wrist: {", ["unknown joint 'wrist'", "passive.wrist"]),
    ("system.yaml", "frame: tip,", "frame: hand,", ["unknown frame 'hand'", "outputs.tip.frame", "arm3"]),
    ("system.yaml", "components: [x, y]", "components: [x, w]", ["outputs.tip.components"]),
    ("system.yaml", "stiffness: 50.0", "stiffness: -5", ["passive.joint3.stiffness", ">= 0"]),
    ("task.yaml", "rho_inf: 0.5", "rho_inf: 1.5", ["scheme.rho_inf", "[0.0, 1.0]"]),
    ("task.yaml", "nodes: 100", "nodes: 2", ["horizon.nodes", ">= 3"]),
    ("task.yaml", "nodes: 100", "nodes: many", ["horizon.nodes", "integer"]),
    ("task.yaml", "radius: 1.0", "radius: -1.0", ["paths.tip.radius", "> 0"]),
    ("task.yaml", "type: line", "type: spiral", ["paths.cart.type", "line"]),
    ("task.yaml", "  tip: {type: arc", "  hand: {type: arc", ["unknown output 'hand'", "cart, tip"]),
    ("task.yaml", "time_law: quintic", "time_law: cubic", ["time_law", "quintic"]),
    ("task.yaml", "joints: [joint3]", "joints: [joint1]", ["objective[0]", "passive joint 'joint1'"]),
    ("task.yaml", "seed: {joint1", "seed: {jointZ", ["initial_guess.seed.jointZ", "joint3"]),
    ("task.yaml", "solver: {", "solver: {speed: 3, ", ["solver.speed", "unknown key"]),
    ("task.yaml", "solver: {", "solver: {max_time_s: 0, ", ["solver.max_time_s", "> 0"]),
    (
        "task.yaml",
        "formulation: minimal",
        "formulation: minimal\nformulation: absolute",
        ["duplicate key 'formulation'", "line 14", "task.yaml"],
    ),
]


@pytest.mark.parametrize("fname,old,new,words", CASES, ids=[c[3][0] for c in CASES])
def test_bad_files(robot, tmp_path, capsys, fname, old, new, words):
    _edit(robot / fname, old, new)
    out = tmp_path / "run"
    code, err = _plan(capsys, robot / "task.yaml", out)
    assert code == 2
    assert err.count("\n") == 1, err  # one paragraph
    for w in words:
        assert w in err, (w, err)
    assert "Traceback" not in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["robot"]  # nothing half-written


def test_stabilized_needs_gauss_newton(robot, tmp_path, capsys):
    _edit(robot / "task.yaml", "rho_inf: 0.5}", "rho_inf: 0.5, stabilized: true}")
    _edit(robot / "task.yaml", "solver: {", "solver: {hessian: exact, ")
    out = tmp_path / "run"
    code, err = _plan(capsys, robot / "task.yaml", out)
    assert code == 2 and err.count("\n") == 1, err
    for w in ("task.yaml", "scheme.stabilized", "gauss-newton"):
        assert w in err, (w, err)
    assert not out.exists()


def test_missing_task(tmp_path, capsys):
    code, err = _plan(capsys, tmp_path / "none.yaml", tmp_path / "run")
    assert code == 2 and "none.yaml" in err and "not found" in err


def test_malformed_yaml(robot, tmp_path, capsys):
    (robot / "task.yaml").write_text("horizon: {pre: 0.2, motion: [1.5\n")
    code, err = _plan(capsys, robot / "task.yaml", tmp_path / "run")
    assert code == 2 and "malformed YAML" in err and "line" in err


def test_yaml_is_parsed_safely(robot, tmp_path, capsys):
    (robot / "task.yaml").write_text("system: !!python/object/apply:os.system ['echo pwned']\n")
    code, err = _plan(capsys, robot / "task.yaml", tmp_path / "run")
    assert code == 2 and "malformed YAML" in err


@pytest.mark.parametrize(
    "text,words",
    [
        ("<robot name='r'><link name='a'/>", ["malformed URDF", "XML"]),
        ("<notarobot/>", ["not a URDF", "<notarobot>"]),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='hinge'><parent link='a'/>"
            "<child link='a'/></joint></robot>",
            ["joint 'j'", "type 'hinge'"],
        ),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
            "<child link='b'/></joint></robot>",
            ["joint 'j'", "<child link"],
        ),
    ],
)
def test_malformed_urdf(robot, tmp_path, capsys, text, words):
    (robot / "robot.urdf").write_text(text)
    code, err = _plan(capsys, robot / "task.yaml", tmp_path / "run")
    assert code == 2
    assert "robot.urdf" in err and "system.yaml" in err
    for w in words:
        assert w in err, (w, err)


def test_path_out_of_reach(robot, tmp_path, capsys):
    _edit(robot / "task.yaml", "radius: 1.0", "radius: 3.0")
    code, err = _plan(capsys, robot / "task.yaml", tmp_path / "run")
    assert code == 2
    assert "output 'tip'" in err and "node 0" in err and "t = 0.0000 s" in err


@pytest.mark.parametrize(
    "flag,value,words",
    [("--rho-inf", "-0.5", ["--rho-inf", "[0, 1]"]), ("--nodes", "2", ["--nodes", ">= 3"])],
)
def test_bad_flags(tmp_path, capsys, flag, value, words):
    code, err = _plan(capsys, SERIAL_DIR / "task.yaml", tmp_path / "run", flag, value)
    assert code == 2
    for w in words:
        assert w in err


def test_non_converged_solve(robot, tmp_path, capsys):
    _edit(robot / "task.yaml", "max_iterations: 50", "max_iterations: 1")
    out = tmp_path / "run"
    code, err = _plan(capsys, robot / "task.yaml", out)
    assert code == 1
    assert "max_iterations" in err and "max servo error" in err and "max dynamics residual" in err
    assert not out.exists()
    diag = tmp_path / "run.failed"
    assert (diag / "result.npz").is_file() and (diag / "summary.json").is_file()
    import json

    summary = json.loads((diag / "summary.json").read_text())
    assert summary["converged"] is False and summary["status"] == "max_iterations"


def test_robot_flag(capsys, tmp_path):
    """--robot picks an example-robot-data robot for the task's overlay; unknown names list
    the available ones."""
    ur5 = SERIAL_DIR.parent / "ur5_elastic" / "task.yaml"
    code = main(["plan", "--tol", "0", str(ur5), "--out", str(tmp_path / "run"), "--robot", "ur6"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown robot 'ur6'" in err and "ur5" in err and "panda" in err
    assert main(["plan", "--tol", "0", "-", "--robot", "list"]) == 0
    assert "ur5" in capsys.readouterr().out.split()
