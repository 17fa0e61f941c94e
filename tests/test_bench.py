"""The benchmarks in ``benchmarks/`` keep working: the harness on a tiny configuration,
the peers solve the same problem as ffplanner (J and u agree at N = 100, where every
peer converges from the cold rigid guess), the tables and the docs writer; and the
flexible-link generator writes files that load and a model that solves. Timings are
never asserted here: speed is measured by ``python3 -m benchmarks``."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from factories import given_grid_task

from benchmarks import common, peers
from benchmarks.compare import compare_serial, group, ratios
from benchmarks.docs_writer import MARKERS, page, targets
from benchmarks.report import markdown
from benchmarks.run import BenchConfig, main
from ffplanner.errors import ConfigError
from ffplanner.model.flexible import FlexibleLink, write_flexible_link
from ffplanner.model.system import System
from ffplanner.planner import plan

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent


def _require(name: str) -> None:
    """Skip with the peer's own reason (and install command) when it cannot run here."""
    reason = peers.get(name).missing()
    if reason:
        pytest.skip(f"{name}: {reason}")


@pytest.fixture(scope="module")
def casadi_group():
    """ffplanner and both IPOPT peers at N = 100, one repeat."""
    _require("casadi_sx")
    runs = compare_serial(100, 1, ("ffplanner", "casadi_sx", "ipopt_ffnlp"))
    return group(100, runs)


def _by_solver(grp):
    return {r["solver"]: r for r in grp["runs"]}


def test_casadi_peers_solve_the_same_problem(casadi_group):
    """The hand-written CasADi peer (Lagrangian dynamics, analytic IK guess) reaching
    ffplanner's J and u checks both transcriptions; IPOPT on ffplanner's own NLP too."""
    runs = _by_solver(casadi_group)
    ff, sx, fb = runs["ffplanner"], runs["casadi_sx"], runs["ipopt_ffnlp"]
    assert ff["converged"] and sx["converged"] and fb["converged"]
    assert abs(sx["objective"] - ff["objective"]) <= 1e-6 * ff["objective"]
    assert abs(fb["objective"] - ff["objective"]) <= 1e-6 * ff["objective"]
    assert sx["extra"]["max_constraint_violation"] < 1e-8
    assert np.allclose(sx["extra"]["max_abs_u"], ff["extra"]["max_abs_u"], rtol=1e-5)


def test_runs_record_build_first_solve_and_repeats(casadi_group):
    rep = json.loads(json.dumps(casadi_group, default=str))
    for r in rep["runs"]:
        assert r["nodes"] == 100 and r["repeats"] == 1
        assert r["solve_s"] > 0 and r["setup_s"] > 0
        assert math.isclose(r["total_s"], r["setup_s"] + r["solve_s"], rel_tol=1e-12)
        # from scratch = the build plus the first solve, which is not among the repeats
        assert r["scratch_s"] > r["build_s"] > 0
    sx = _by_solver(rep)["casadi_sx"]
    assert sx["build_s"] == pytest.approx(sx["extra"]["model_s"] + sx["extra"]["nlpsol_s"])
    ra = rep["ratios"]
    assert ra["ffplanner"]["solve"] == ra["ffplanner"]["total"] == ra["ffplanner"]["scratch"] == 1.0
    # nlpsol dominates a CasADi solve from scratch
    assert ra["casadi_sx"]["setup_dominated"]
    md = markdown({"peers": [casadi_group]})
    assert md.count("| 100 |") == 3 and "setup-dominated" in md
    # ffplanner first, then the peers from the fastest repeated solve on
    lines = [ln for ln in md.splitlines() if ln.startswith("| 100 |")]
    assert "ffplanner (SQP" in lines[0]


def test_acados_solves_ffplanners_discretization():
    """acados on exactly ffplanner's discretization and guess reaches ffplanner's J
    (1e-6 relative) and servo error; runs where acados is installed (see the peer's
    install command), skipped with that command elsewhere."""
    _require("acados")
    ff, ac = compare_serial(100, 1, ("ffplanner", "acados"))
    assert ff.converged and ac.converged, ac.extra.get("status")
    assert abs(ac.objective - ff.objective) <= 1e-6 * ff.objective
    assert ac.extra["max_servo_error"] < 1e-9
    assert np.allclose(ac.extra["max_abs_u"], ff.extra["max_abs_u"], rtol=1e-5)
    assert ac.extra["codegen_s"] > 0 and ac.build_s >= ac.extra["codegen_s"]


def test_acados_trajectory_is_ffplanners():
    """Node by node, acados' β and u are ffplanner's (the same discretization, not only
    the same J); its cold start is set anew, so a second solve repeats the first."""
    _require("acados")
    from benchmarks.peers.acados_sqp import AcadosSQP

    nodes = 60
    res = plan(given_grid_task(common.SERIAL_TASK).override(nodes=nodes))
    peer = AcadosSQP(nodes)
    try:
        peer.build()
        first, second = peer.solve(), peer.solve()
        X = np.array([peer.solver.get(k, "x") for k in range(nodes)])
    finally:
        peer.close()
    assert first.converged and first.iterations == second.iterations
    assert second.objective == pytest.approx(first.objective, rel=1e-12)
    assert np.allclose(X[:, :4], res.q, atol=1e-7)
    assert np.allclose(X[:, 16:19], res.u, rtol=1e-5, atol=1e-6 * np.abs(res.u).max())
    assert peer.workdir is None


def test_ratios_and_setup_dominated_from_known_runs():
    from benchmarks.common import Run

    def run(name, setup, solve, build, first):
        return Run(name, 100, 1.0, 4, True, setup, solve, setup + solve, 3, build, build + first)

    ra = ratios([run("ffplanner", 0.01, 0.02, 0.0, 0.03), run("peer", 0.001, 0.04, 2.0, 0.021)])
    assert ra["peer"]["solve"] == pytest.approx(2.0)
    assert ra["peer"]["total"] == pytest.approx(0.041 / 0.03)
    assert ra["peer"]["scratch"] == pytest.approx(2.021 / 0.03)
    assert ra["peer"]["setup_dominated"] and not ra["ffplanner"]["setup_dominated"]


def test_missing_peer_is_skipped_with_the_reason(monkeypatch):
    cls = peers.get("acados")
    monkeypatch.setattr(cls, "missing", classmethod(lambda c: "not here: pip install it"))
    ok, skipped = peers.available(("ffplanner", "acados"))
    assert ok == ("ffplanner",) and skipped == {"acados": "not here: pip install it"}
    with pytest.raises(ValueError, match="unknown solver"):
        peers.get("nope")


def test_smoke_run_writes_json_markdown_and_docs(tmp_path, monkeypatch, capsys):
    """The command line on the scaling sections (ffplanner only), then the docs writer
    on its report: the README is only touched between its markers."""
    out = tmp_path / "bench"
    assert main(["--smoke", "--quiet", "--sections", "horizon,dof,robots", "--out", str(out)]) == 0
    rep = json.loads((out / "bench.json").read_text())
    assert "peers" not in rep
    (robot,) = rep["robots"]
    # the final grid is one of the levels', solved again cold on that grid
    assert robot["name"] == "double_pendulum_elastic" and robot["levels"]
    assert robot["nodes"] in [lv["nodes"] for lv in robot["levels"]]
    assert robot["final_grid"]["converged"] and robot["final_grid"]["iterations"] >= 1
    assert robot["levels_solve_s"] <= robot["plan_wall_s"]
    assert [row["nodes"] for row in rep["horizon"]["rows"]] == [20, 40]
    assert all(row["peak_memory_mb"] > 0 for row in rep["horizon"]["rows"])
    assert [row["dof"] for row in rep["dof"]["rows"]] == [3, 4]
    assert np.isfinite(rep["horizon"]["exponent_per_iteration"])
    md = (out / "bench.md").read_text()
    assert "Fitted exponents" in md and "| 2 | 3 |" in md
    doc = tmp_path / "performance.md"
    assert main(["docs", str(out / "bench.json"), str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# Performance") and "p = " in text and "### Scaling in the horizon" in text
    assert "### The real-robot cases" in text and "double_pendulum_elastic" in text
    assert "memory linear in N" in targets(rep)
    with pytest.raises(SystemExit):
        main(["--sections", "nope", "--out", str(out)])


def test_docs_page_from_a_peers_report(casadi_group):
    rep = {"config": {"peer_nodes": [100], "peer_repeats": [1]}, "peers": [casadi_group], "skipped": {}}
    text = page(rep)
    assert "CasADi SX by hand + IPOPT" in text and "### Reading the table" in text
    assert "N = 100: J of all 3 within 0.5 %" in text
    assert MARKERS[0] in (ROOT / "README.md").read_text()


def test_script_form_runs_from_a_checkout(tmp_path):
    """``python3 benchmarks/run.py`` works from the checkout without installing it."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "table", str(tmp_path / "none.json")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode != 0 and "none.json" in proc.stderr  # it imported and ran
    assert "ModuleNotFoundError" not in proc.stderr


def test_config_validates():
    with pytest.raises(ValueError):
        BenchConfig(peer_nodes=(100, 400), peer_repeats=(1,))
    with pytest.raises(ValueError):
        BenchConfig(solvers=("ffplanner", "nope"))
    assert BenchConfig().with_repeats(2).peer_repeats == (2, 2, 2)
    with pytest.raises(ValueError, match="unknown robot cases"):
        BenchConfig(robot_cases=("nope",))


def test_serial_reference_matches_the_task_file():
    from ffplanner.transcription.nlp import transcribe

    task = given_grid_task(common.SERIAL_TASK).override(nodes=37)
    nlp = transcribe(task.problem, task.transcription)
    assert np.allclose(common.serial_reference(nlp.t), nlp.y_des, atol=1e-12)
    t, h = common.serial_grid(37)
    assert np.allclose(t, nlp.t) and h == pytest.approx(nlp.t[1] - nlp.t[0])


def test_fit_exponent():
    x = [400, 800, 1600, 3200]
    assert common.fit_exponent(x, [3e-5 * v**1.1 for v in x]) == pytest.approx(1.1)
    assert math.isnan(common.fit_exponent([1], [1]))


def test_the_package_calls_no_nlp_solver():
    """The library stays free of the peers' solvers: they live in benchmarks/."""
    for path in (ROOT / "ffplanner").rglob("*.py"):
        text = path.read_text()
        assert "nlpsol" not in text and "acados" not in text, path
    assert not (ROOT / "ffplanner" / "bench.py").exists()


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
