"""The typed run record: what a plan writes reads back equal, bad fields are named."""

from __future__ import annotations

import json

import pytest

from ffplanner.run.run_info import RunInfo, RunInfoError, SolverRecord


def test_serial_run_record_round_trips(serial_result):
    info = serial_result.info
    assert info.nodes == len(serial_result.t) and info.formulation == "minimal"
    assert info.solver is not None and info.solver.termination
    text = json.dumps(info.as_dict())  # what result.npz and summary.json hold
    back = RunInfo.from_dict(json.loads(text), nodes=len(serial_result.t), nq=serial_result.q.shape[1])
    assert back == info


def test_saved_result_keeps_the_record(serial_result, tmp_path):
    path = tmp_path / "result.npz"
    serial_result.save(path)
    loaded = type(serial_result).load(path)
    assert loaded.info == serial_result.info


def test_unknown_keys_are_kept_and_written_back():
    info = RunInfo.from_dict({"nodes": 5, "written_by_a_newer_version": [1, 2]})
    assert info.nodes == 5 and info.extra == {"written_by_a_newer_version": [1, 2]}
    assert info.as_dict()["written_by_a_newer_version"] == [1, 2]


def test_optional_fields_stay_out_of_the_json_when_absent():
    out = RunInfo(nodes=3).as_dict()
    assert "beta" not in out and "task" not in out
    assert out["zero_dynamics"] is None and out["urdf"] is None  # always-present keys


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("plane", "ab", "one of xy, xz, yz"),
        ("urdf", 3, "a string"),
        ("pre", float("inf"), "a finite number"),
        ("nodes", 2.5, "an integer"),
        ("package_dirs", [1], "a list of strings"),
        ("output_frames", {"tip": 1}, "frame names"),
        ("stabilized", "yes", "true or false"),
        ("beta", [[1.0], [1.0, 2.0]], "equal rows"),
    ],
)
def test_a_bad_field_is_named(field, value, expected):
    with pytest.raises(RunInfoError, match=f"'{field}'.*{expected}"):
        RunInfo.from_dict({field: value})


def test_tables_are_checked_against_the_grid():
    with pytest.raises(RunInfoError, match="beta"):
        RunInfo.from_dict({"beta": [[0.0]] * 4}, nodes=5)
    with pytest.raises(RunInfoError, match="body_coordinates"):
        RunInfo.from_dict({"body_coordinates": {"arm": [0, 1, 9]}}, nq=6)


def test_solver_record_reads_back():
    info = RunInfo.from_dict({"solver": {"termination": "acceptable", "soc_steps": 2, "future": 1}})
    assert info.solver == SolverRecord(termination="acceptable", soc_steps=2)


def test_the_plan_records_the_damped_strategy_and_reads_it_back(tmp_path):
    """The SQP's damped Gauss–Newton counts reach the run's record and its folder."""
    from ffplanner.planner import build, make_result
    from ffplanner.run.result import Result
    from ffplanner.solvers import sqp
    from ffplanner.transcription.guess import rigid_guess
    from tests.factories import serial_task

    task = serial_task(nodes=20)
    nlp = build(task.problem, task.transcription)
    res = sqp.solve(nlp, rigid_guess(nlp, task.problem.seed), task.solver)
    res.damped_steps, res.max_damping = 3, 0.25  # as a damped solve leaves them
    result = make_result(nlp, res, 0.0)
    assert (result.info.solver.damped_steps, result.info.solver.max_damping) == (3, 0.25)
    result.save(tmp_path / "run")
    back = Result.load(tmp_path / "run")
    assert (back.info.solver.damped_steps, back.info.solver.max_damping) == (3, 0.25)
