"""``ffplanner export``: samples at a controller's rate, CSV / rosbag2 / NPZ / JSON, bad input."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest
from factories import SERIAL_SYSTEM, serial_task

import ffplanner
from ffplanner.cli import main
from ffplanner.run.export import ExportOptions, sample_at_rate
from ffplanner.run.export_formats import read_ros2


@pytest.fixture(scope="module")
def run200(tmp_path_factory):
    """The serial reference on the paper's grid at N = 200 (tol 0), as a run folder."""
    result = ffplanner.plan(serial_task(nodes=200))
    assert result.converged
    out = tmp_path_factory.mktemp("export") / "serial200"
    ffplanner.write_run(result, out)
    return out, result


def _read_csv(path):
    with open(path, encoding="utf-8") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    rows = list(csv.reader(lines))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_at_1khz_one_row_per_ms_and_matches_u(run200, tmp_path):
    run, result = run200
    out = tmp_path / "u.csv"
    assert main(["export", str(run), "--rate", "1000", "--format", "csv", "--out", str(out)]) == 0
    header, data = _read_csv(out)
    T = result.t[-1] - result.t[0]
    assert header[0] == "t"
    assert header[1:4] == [f"u.{a}" for a in result.actuator_names]
    assert header[4:8] == [f"q.{j}" for j in result.joint_names]
    assert header[8] == "v.cart_x" and header[12] == "a.cart_x"
    t = data[:, 0]
    assert len(t) == int(round(T * 1000)) + 1
    np.testing.assert_allclose(np.diff(t), 1e-3, atol=1e-9)
    assert t[0] == 0.0 and t[-1] == pytest.approx(T, abs=1e-12)
    # the CSV resolves the plan's u: its linear interpolant at every node is within 5 %
    u_csv = data[:, 1:4]
    umax = np.abs(result.u).max(axis=0)
    for i in range(3):
        at_nodes = np.interp(result.t - result.t[0], t, u_csv[:, i])
        assert np.abs(at_nodes - result.u[:, i]).max() <= 0.05 * umax[i]
    # and q is the plan's at the nodes (Hermite through the node values)
    q_csv = data[:, 4:8]
    for i in range(4):
        at_nodes = np.interp(result.t - result.t[0], t, q_csv[:, i])
        assert np.abs(at_nodes - result.q[:, i]).max() < 1e-3
    units = open(out, encoding="utf-8").readline()
    assert "u.cart_x [N]" in units and "u.joint1 [N m]" in units and "q.joint3 [rad]" in units


def test_rosbag_reads_back_as_one_joint_trajectory(run200, tmp_path):
    run, result = run200
    out = tmp_path / "bag"
    assert main(["export", str(run), "--rate", "250", "--format", "ros2", "--out", str(out)]) == 0
    assert (out / "metadata.yaml").is_file()
    msgs = read_ros2(out)
    assert len(msgs) == 1
    traj = msgs[0]
    assert list(traj.joint_names) == list(result.actuator_names)
    T = result.t[-1] - result.t[0]
    assert len(traj.points) == int(round(T * 250)) + 1
    for p in traj.points:
        assert len(p.effort) == 3 and len(p.positions) == 3
        assert len(p.velocities) == 3 and len(p.accelerations) == 3
    tfs = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points])
    np.testing.assert_allclose(np.diff(tfs), 1 / 250, atol=1e-9)
    eff = np.array([p.effort for p in traj.points])
    ref = np.array([np.interp(tfs, result.t - result.t[0], result.u[:, i]) for i in range(3)]).T
    np.testing.assert_allclose(eff, ref, atol=1e-9 * np.abs(result.u).max())


def test_npz_and_json_hold_the_same_samples(run200, tmp_path):
    run, _ = run200
    assert (
        main(["export", str(run), "--rate", "100", "--format", "npz", "--out", str(tmp_path / "s.npz")]) == 0
    )
    assert (
        main(["export", str(run), "--rate", "100", "--format", "json", "--out", str(tmp_path / "s.json")])
        == 0
    )
    z = np.load(tmp_path / "s.npz")
    doc = json.loads((tmp_path / "s.json").read_text())
    np.testing.assert_allclose(z["u"], np.array(doc["u"]))
    np.testing.assert_allclose(z["q"], np.array(doc["q"]))
    assert list(z["actuator_names"]) == doc["actuator_names"]
    assert doc["units"]["v.joint3"] == "rad/s"


def test_non_uniform_grid(run200):
    """Drop every other node in the first half: varying steps, u still met at the nodes."""
    _, result = run200
    keep = np.r_[np.arange(0, 100, 2), np.arange(100, len(result.t))]
    sub = replace(
        result, **{k: getattr(result, k)[keep] for k in ("t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des")}
    )
    table = sample_at_rate(sub, ffplanner.System.from_file(SERIAL_SYSTEM), 2000.0)
    assert np.ptp(np.diff(sub.t)) > 0.009  # steps of 0.01 s and 0.02 s
    for i in range(3):  # numpy's own linear interpolant on the non-uniform nodes
        ref = np.interp(table.t, sub.t - sub.t[0], sub.u[:, i])
        np.testing.assert_allclose(table.u[:, i], ref, atol=1e-9 * np.abs(sub.u).max())
    np.testing.assert_allclose(table.q[[0, -1]], sub.q[[0, -1]], atol=1e-12)
    # q stays within the Hermite interpolant's error of numpy's linear one
    for i in range(4):
        lin = np.interp(table.t, sub.t - sub.t[0], sub.q[:, i])
        assert np.abs(table.q[:, i] - lin).max() < 5e-3


def test_bad_input_exits_2(run200, tmp_path, capsys):
    run, _ = run200
    assert main(["export", str(tmp_path / "none"), "--rate", "100", "--out", str(tmp_path / "a.csv")]) == 2
    assert "result.npz" in capsys.readouterr().err
    for rate in ("0", "-5", "nan", "inf"):
        assert main(["export", str(run), "--rate", rate, "--out", str(tmp_path / "a.csv")]) == 2
        assert "--rate" in capsys.readouterr().err
    assert not (tmp_path / "a.csv").exists()
    mine = tmp_path / "mine.csv"
    mine.write_text("precious\n")
    assert main(["export", str(run), "--rate", "100", "--out", str(mine)]) == 2
    assert "--force" in capsys.readouterr().err and mine.read_text() == "precious\n"
    assert main(["export", str(run), "--rate", "100", "--out", str(mine), "--force"]) == 0
    assert mine.read_text().startswith("# ffplanner export")
    # a folder that is not a bag is never replaced, even with --force
    assert main(["export", str(run), "--rate", "100", "--format", "ros2", "--out", str(run), "--force"]) == 2
    assert (run / "result.npz").is_file()
    with pytest.raises(ffplanner.FFPlannerError):
        ExportOptions(rate=100.0, format="xlsx")
    leftovers = [p.name for p in tmp_path.iterdir() if "ffplanner-tmp" in p.name]
    assert leftovers == []
