"""Sweeps on a Dask LocalCluster: rows for every case, failures as rows, bad input."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pytest
from factories import serial_task

from ffplanner.analysis.replay import system_for_run
from ffplanner.cli import main
from ffplanner.errors import ConfigError, FFPlannerError, UnknownNameError
from ffplanner.problem.parameters import apply_parameters, expand, parse_param, valid_parameters, validate
from ffplanner.sweep import sweep, write_sweep

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

TASK = Path(__file__).resolve().parents[1] / "robots" / "serial_cart" / "task.yaml"


@pytest.fixture(scope="module")
def task():
    return serial_task()


@pytest.fixture(scope="module")
def grid():
    """2 x 2 on a threaded LocalCluster with one forced failure: N = 30 needs 10 SQP
    iterations and N = 100 needs 4, so a cap of 6 fails the first case only."""
    return sweep(
        TASK, {"nodes": ["30", "100"], "max_iterations": [6, 50], "tol": [0]}, workers=2, processes=False
    )


def test_sweep_returns_every_case_as_a_row(grid):
    assert [r["case"] for r in grid.rows] == ["case_000", "case_001", "case_002", "case_003"]
    assert [(r["nodes"], r["max_iterations"]) for r in grid.rows] == [(30, 6), (30, 50), (100, 6), (100, 50)]
    for r in grid.rows:
        if (r["nodes"], r["max_iterations"]) == (30, 6):
            assert r["status"] == "max_iterations" and not r["converged"]
            assert r["iterations"] == 6
        else:
            assert r["status"] == "converged" and r["converged"]
            assert 0.015 < r["objective"] < 0.017
            assert 0.1 < r["max_abs_beta"] < 0.3
    assert len(grid.failed) == 1
    assert grid.scheduler.startswith("LocalCluster")


def test_write_sweep_table_plot_and_cases(tmp_path, grid):
    out = write_sweep(tmp_path / "sw", grid)
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert {
        "nodes",
        "max_iterations",
        "status",
        "objective",
        "iterations",
        "solve_time_s",
        "max_abs_beta",
    } <= set(rows[0])
    assert [r["status"] for r in rows] == [g["status"] for g in grid.rows]
    assert float(rows[1]["objective"]) == pytest.approx(grid.rows[1]["objective"])
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["params"] == {"nodes": [30, 100], "max_iterations": [6, 50], "tol": [0.0]}
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in (out / "cases").iterdir()) == [r["case"] for r in grid.rows]
    # a case folder knows its task and overrides, so replay rebuilds the same system
    res, sys, ref = system_for_run(out / "cases" / "case_001")
    assert res.info.overrides == {"nodes": 30, "max_iterations": 50, "tol": 0.0}
    assert len(res.t) == 30 and ref is not None


def test_passive_parameters_rebuild_the_system(task):
    t = apply_parameters(task, {"stiffness.joint3": 20.0, "damping.joint3": 0.0, "nodes": 60})
    sys = t.problem.system
    i = sys.passive_v[0]
    assert sys.K[i] == 20.0 and sys.D[i] == 0.0
    assert task.problem.system.K[i] == 50.0  # the original is untouched
    assert t.problem.reference.horizon.nodes == 60
    q, v = np.full(sys.nq, 0.1), np.full(sys.nv, 0.2)
    r_soft = sys.dynamics(q, v, np.zeros(sys.nv), np.zeros(sys.nu))
    r_orig = task.problem.system.dynamics(q, v, np.zeros(sys.nv), np.zeros(sys.nu))
    assert r_orig[i] - r_soft[i] == pytest.approx(30.0 * 0.1 + 0.25 * 0.2)


def test_stabilized_is_a_boolean_parameter(task):
    assert validate(task, {"stabilized": ["true", "no", True]}) == {"stabilized": [True, False, True]}
    assert apply_parameters(task, {"stabilized": "true"}).transcription.stabilized
    with pytest.raises(ConfigError, match="true or false"):
        validate(task, {"stabilized": ["maybe"]})


def test_expand_is_the_cartesian_product():
    cases = expand({"a": [1, 2], "b": [3, 4, 5]})
    assert len(cases) == 6 and cases[0] == {"a": 1, "b": 3} and cases[-1] == {"a": 2, "b": 5}


def test_unknown_parameter_lists_the_valid_names(task):
    with pytest.raises(UnknownNameError) as exc:
        validate(task, {"stiffnes.joint3": [1.0]})
    msg = str(exc.value)
    for name in valid_parameters(task):
        assert name in msg
    assert "stiffness.joint3" in valid_parameters(task)


def test_empty_and_bad_values(task):
    with pytest.raises(ConfigError, match="no values"):
        parse_param("nodes=")
    with pytest.raises(ConfigError, match="NAME=V1"):
        parse_param("nodes")
    with pytest.raises(ConfigError, match="empty value list"):
        validate(task, {"nodes": []})
    with pytest.raises(ConfigError, match="integer >= 3"):
        validate(task, {"nodes": [2.5]})
    with pytest.raises(ConfigError, match=r"\[0, 1\]"):
        validate(task, {"rho_inf": [1.5]})
    with pytest.raises(ConfigError, match=">= 0"):
        validate(task, {"damping.joint3": [-1]})
    # checked by the class the value goes into, reported at the sweep's field
    for name, bad in (("nodes", 2), ("rho_inf", 1.5), ("stiffness.joint3", -2.0), ("tol", -1.0)):
        with pytest.raises(ConfigError) as info:
            validate(task, {name: [bad]})
        assert info.value.field == f"--param {name}"


def test_unreachable_scheduler_fails_fast():
    t0 = time.perf_counter()
    with pytest.raises(FFPlannerError, match="cannot reach the Dask scheduler"):
        sweep(TASK, {"nodes": [30]}, scheduler="tcp://127.0.0.1:1", timeout=2.0)
    assert time.perf_counter() - t0 < 10.0


def test_cli_bad_input(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["sweep", str(TASK), "--param", "nodez=30", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nodez" in err and "rho_inf" in err and "damping.joint3" in err
    assert main(["sweep", str(TASK), "--param", "rho_inf=", "--out", str(out)]) == 2
    assert "no values" in capsys.readouterr().err
    assert main(["sweep", str(TASK), "--out", str(out)]) == 2
    assert (
        main(["sweep", str(TASK), "--param", "nodes=30", "--scheduler", "nonsense", "--out", str(out)]) == 2
    )
    assert "--scheduler" in capsys.readouterr().err
    assert not out.exists()


def test_a_raising_case_is_a_row():
    from ffplanner.sweep import run_case

    out = run_case(str(TASK), {"nodes": 30, "damping.joint3": -1.0})
    assert out.result is None
    assert out.row["status"] == "error" and not out.row["converged"]
    assert "ConfigError" in out.row["error"] and "damping.joint3" in out.row["error"]
    assert np.isnan(out.row["objective"])


def test_cli_sweep_with_replay(tmp_path, capsys):
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                str(TASK),
                "--param",
                "nodes=40",
                "--param",
                "tol=0",
                "--threads",
                "--workers",
                "1",
                "--replay",
                "--no-cases",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1 and rows[0]["status"] == "converged"
    assert 1e-4 < float(rows[0]["replay_max.tip"]) < 0.05
    assert not (out / "cases").exists()
    assert "1 cases, 0 failed" in capsys.readouterr().out


def test_worker_processes_send_results_back():
    """The default LocalCluster uses worker processes: rows and results cross by pickle."""
    sw = sweep(TASK, {"nodes": [30], "tol": [0]}, workers=1, processes=True)
    assert len(sw.rows) == 1 and sw.rows[0]["converged"]
    res = sw.results[0]
    assert res.q.shape == (30, 4) and res.info.overrides == {"nodes": 30, "tol": 0.0}
    assert res.objective == pytest.approx(sw.rows[0]["objective"])


def test_formulation_parameter(task):
    assert validate(task, {"formulation": ["minimal", "absolute"]}) == {
        "formulation": ["minimal", "absolute"]
    }
    with pytest.raises(ConfigError, match="minimal"):
        validate(task, {"formulation": ["relative"]})
    assert apply_parameters(task, {"formulation": "absolute"}).formulation == "absolute"
