"""The benchmark harness stays working (tiny smoke configuration, N = 20), the hand-written
CasADi peer solves the same problem as ffplanner, and the flexible-link generator writes
files that load and a model that solves. Timings are never asserted here: performance is
measured by scripts/bench_serial.py, scripts/bench/ and ``ffplanner bench``."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from factories import given_grid_task

from ffplanner import bench
from ffplanner.errors import ConfigError
from ffplanner.model.flexible import FlexibleLink, write_flexible_link
from ffplanner.model.system import System
from ffplanner.planner import plan

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

casadi = pytest.importorskip("casadi")


@pytest.fixture(scope="module")
def smoke_report():
    cfg = bench.BenchConfig.smoke()
    return bench.run_benchmarks(cfg, ("serial", "horizon", "dof"))


def test_smoke_report_is_complete_and_serializable(smoke_report):
    rep = json.loads(json.dumps(smoke_report, default=str))
    runs = {r["solver"]: r for r in rep["serial"]["runs"]}
    assert set(runs) == {"ffplanner", "casadi_sx", "ipopt_ffnlp"}
    for r in runs.values():
        assert r["nodes"] == 20 and r["repeats"] == 1
        assert r["converged"], r["solver"]
        assert r["solve_s"] > 0 and r["setup_s"] > 0
        assert math.isclose(r["total_s"], r["setup_s"] + r["solve_s"], rel_tol=1e-12)
    assert rep["serial"]["ratios"]["ffplanner"]["solve"] == 1.0
    assert [row["nodes"] for row in rep["horizon"]["rows"]] == [20, 40]
    assert all(row["peak_memory_mb"] > 0 for row in rep["horizon"]["rows"])
    assert [row["dof"] for row in rep["dof"]["rows"]] == [3, 4]
    assert np.isfinite(rep["horizon"]["exponent_per_iteration"])
    md = bench.markdown(smoke_report)
    assert md.count("| 20 |") >= 4 and "Fitted exponents" in md and "| 2 | 3 |" in md


def test_casadi_peer_solves_the_same_problem(smoke_report):
    """Peer (a) is written independently (Lagrangian dynamics, analytic IK guess): it
    reaching ffplanner's J and u at N = 20 checks both transcriptions."""
    runs = {r["solver"]: r for r in smoke_report["serial"]["runs"]}
    ff, sx = runs["ffplanner"], runs["casadi_sx"]
    assert abs(sx["objective"] - ff["objective"]) <= 1e-6 * ff["objective"]
    assert sx["extra"]["max_constraint_violation"] < 1e-8
    assert np.allclose(sx["extra"]["max_abs_u"], ff["extra"]["max_abs_u"], rtol=1e-5)


def test_serial_reference_matches_the_task_file():
    from ffplanner.transcription.nlp import transcribe

    task = given_grid_task(bench.SERIAL_TASK).override(nodes=37)
    nlp = transcribe(task.problem, task.transcription)
    assert np.allclose(bench.serial_reference(nlp.t), nlp.y_des, atol=1e-12)


def test_fit_exponent():
    x = [400, 800, 1600, 3200]
    assert bench.fit_exponent(x, [3e-5 * v**1.1 for v in x]) == pytest.approx(1.1)
    assert math.isnan(bench.fit_exponent([1], [1]))


def test_cli_smoke_writes_json_and_markdown(tmp_path, capsys):
    from ffplanner.cli import main

    out = tmp_path / "bench"
    assert (
        main(["bench", "--smoke", "--no-peers", "--quiet", "--sections", "serial,dof", "--out", str(out)])
        == 0
    )
    rep = json.loads((out / "bench.json").read_text())
    assert [r["solver"] for r in rep["serial"]["runs"]] == ["ffplanner"]
    assert "horizon" not in rep
    assert "| segments n |" in (out / "bench.md").read_text()
    assert main(["bench", "--smoke", "--sections", "nope", "--out", str(out)]) == 2


@pytest.mark.parametrize("n", [2, 3])
def test_flexible_link_files_load_and_solve(tmp_path, n):
    task_path = write_flexible_link(tmp_path / f"flex{n}", n, nodes=40)
    assert sorted(p.name for p in task_path.parent.iterdir()) == ["robot.urdf", "system.yaml", "task.yaml"]
    sys_ = System.from_file(task_path.parent / "system.yaml")
    assert sys_.nv == n + 1 and sys_.nu == 1 and sys_.ny == 1
    p = FlexibleLink(n)
    assert np.allclose(sys_.K[1:], p.joint_stiffness) and sys_.K[0] == 0
    assert np.allclose(sys_.D[1:], p.damping * p.joint_stiffness)
    model = pin.buildModelFromUrdf(str(task_path.parent / "robot.urdf"))
    assert sum(i.mass for i in model.inertias) == pytest.approx(p.cart_mass + p.mass)
    # straight beam: the tip hangs L below the cart
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    assert np.allclose(data.oMf[model.getFrameId("tip")].translation, [0, -p.length, 0])
    res = plan(given_grid_task(task_path))
    assert res.converged, res.status
    assert res.residuals["max_servo_error"] < 1e-9
    assert res.objective > 0
    # non-minimum phase: the beam moves before the tip does (pre-actuation)
    pre = res.t < p.pre - 1e-9
    assert np.max(np.abs(res.q[pre, 1:])) > 1e-4
    assert np.allclose(res.y[pre, 0], -p.stroke / 2, atol=1e-9)


@pytest.mark.parametrize("bad", [0, 65, 2.5, True])
def test_flexible_link_rejects_bad_segments(tmp_path, bad):
    with pytest.raises(ConfigError):
        write_flexible_link(tmp_path, bad)
