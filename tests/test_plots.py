"""Paper-style plots: files, plotted data, shading, units, overlays, the plot command."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _viz_helpers import SERIAL_TASK
from factories import given_grid_task

import ffplanner
from ffplanner.cli import main
from ffplanner.viz.plots import (
    ERROR_FLOOR,
    control_figure,
    joint_figure,
    phase_data,
    phase_figure,
    plot_runs,
    servo_error_figure,
)

PNG = b"\x89PNG\r\n\x1a\n"
NAMES = ["servo_errors.png", "joints.png", "phase.png", "controls.png", "accuracy.png"]


@pytest.fixture(scope="module")
def other():
    """A comparable run: other rho_inf and N (a rho_inf study)."""
    return ffplanner.plan(given_grid_task(SERIAL_TASK).override(nodes=60, rho_inf=0.9))


@pytest.fixture
def close_figures():
    import matplotlib.pyplot as plt

    figs = []
    yield figs
    for f in figs:
        plt.close(f)


def _is_drawn_png(path: Path) -> None:
    import matplotlib.image as mpimg

    data = path.read_bytes()
    assert data.startswith(PNG) and len(data) > 10_000
    img = mpimg.imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 300
    assert np.std(img[..., :3]) > 0.05  # not a blank canvas


def test_plan_writes_the_five_pngs(serial_run_dir):
    for name in NAMES:
        _is_drawn_png(serial_run_dir / name)


def test_phase_diagram_plots_beta_and_beta_dot(serial_run, close_figures):
    fig = phase_figure([serial_run])
    close_figures.append(fig)
    (ax,) = fig.axes
    xy = ax.lines[0].get_xydata()
    np.testing.assert_array_equal(xy[:, 0], serial_run.beta[:, 0])
    np.testing.assert_array_equal(xy[:, 1], serial_run.beta_dot[:, 0])
    np.testing.assert_array_equal(serial_run.beta[:, 0], serial_run.q[:, 3])  # joint3 is beta
    np.testing.assert_array_equal(serial_run.beta_dot[:, 0], serial_run.v[:, 3])
    markers = {ln.get_label(): ln.get_xydata()[0] for ln in ax.lines[1:]}
    np.testing.assert_array_equal(markers["start"], [serial_run.beta[0, 0], serial_run.beta_dot[0, 0]])
    np.testing.assert_array_equal(markers["end"], [serial_run.beta[-1, 0], serial_run.beta_dot[-1, 0]])
    k0 = int(np.argmin(np.abs(serial_run.t - 0.2)))
    np.testing.assert_array_equal(
        markers["motion starts"], [serial_run.beta[k0, 0], serial_run.beta_dot[k0, 0]]
    )
    assert "[rad]" in ax.get_xlabel() and "[rad/s]" in ax.get_ylabel()
    data = phase_data(serial_run)
    assert list(data) == ["joint3"]
    np.testing.assert_array_equal(data["joint3"][0], serial_run.beta[:, 0])


def _spans(ax) -> list[tuple[float, float]]:
    out = []
    for p in ax.patches:  # vertices in the patch's own coordinates: x in data units
        x = p.get_patch_transform().transform(p.get_path().vertices)[:, 0]
        out.append((float(np.min(x)), float(np.max(x))))
    return sorted(out)


def test_time_plots_shade_pre_and_post_actuation_with_units(serial_run, close_figures):
    figs = [servo_error_figure([serial_run]), joint_figure([serial_run]), control_figure([serial_run])]
    close_figures.extend(figs)
    pre, motion = serial_run.info.pre, serial_run.info.motion
    for fig in figs:
        for ax in fig.axes:
            np.testing.assert_allclose(_spans(ax), [(0.0, pre), (pre + motion, serial_run.t[-1])])
            assert "[" in ax.get_ylabel()
        assert fig.axes[-1].get_xlabel() == "time t [s]"
    servo, joints, controls = figs
    assert all(ax.get_yscale() == "log" for ax in servo.axes)
    err = servo.axes[1].lines[0].get_ydata()
    np.testing.assert_array_equal(
        err, np.maximum(np.abs(serial_run.y[:, 1] - serial_run.y_des[:, 1]), ERROR_FLOOR)
    )
    assert "[m]" in joints.axes[0].get_ylabel() and "[rad]" in joints.axes[1].get_ylabel()
    assert "passive" in joints.axes[3].get_ylabel()
    np.testing.assert_array_equal(joints.axes[2].lines[0].get_ydata(), serial_run.q[:, 2])
    assert "[N]" in controls.axes[0].get_ylabel() and "[N m]" in controls.axes[1].get_ylabel()
    np.testing.assert_array_equal(controls.axes[1].lines[0].get_ydata(), serial_run.u[:, 1])


def test_overlay_of_two_runs(serial_run, other, close_figures):
    fig = phase_figure([serial_run, other], ["rho 0.5", "rho 0.9"])
    close_figures.append(fig)
    (ax,) = fig.axes
    traj = [ln for ln in ax.lines if ln.get_label() in ("rho 0.5", "rho 0.9")]
    assert len(traj) == 2
    np.testing.assert_array_equal(traj[1].get_xdata(), other.beta[:, 0])
    assert len(traj[1].get_xdata()) == 60
    fig = control_figure([serial_run, other], ["a", "b"])
    close_figures.append(fig)
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["a", "b"]
    # runs overlay by coordinate name: a run without a coordinate is left out of its axis
    renamed = dataclasses.replace(other, coordinate_names=["s", "joint1", "joint2", "joint3"])
    fig = joint_figure([serial_run, renamed], ["a", "b"])
    close_figures.append(fig)
    assert [len(ax.lines) for ax in fig.axes] == [1, 2, 2, 2]
    np.testing.assert_array_equal(fig.axes[1].lines[1].get_ydata(), other.q[:, 1])


@pytest.mark.slow
def test_plot_command_overlays_runs(serial_run_dir, other, tmp_path, capsys):
    second = ffplanner.write_run(other, tmp_path / "rho09")
    out = tmp_path / "cmp"
    assert main(["plot", str(serial_run_dir), str(second), "--out", str(out)]) == 0
    for name in NAMES:
        _is_drawn_png(out / name)
    assert str(out / "phase.png") in capsys.readouterr().out
    paths = plot_runs(tmp_path / "single", [other])
    assert [p.name for p in paths] == NAMES
    # a result without an accuracy report (an older run) gets the other four
    bare = plot_runs(tmp_path / "bare", [replace(other, accuracy=None)])
    assert [p.name for p in bare] == NAMES[:4]


def test_accuracy_figure_shows_error_tolerance_and_steps(other, close_figures):
    from ffplanner.viz.plots import accuracy_figure

    fig = accuracy_figure([other])
    err_ax, step_ax = fig.axes[:2]
    names = list(other.accuracy.estimated_output_error)
    np.testing.assert_allclose(err_ax.lines[0].get_ydata(), np.maximum(other.accuracy.error[:, 0], 1e-17))
    assert len(err_ax.lines) == len(names) + (1 if other.accuracy.tolerance > 0 else 0)
    np.testing.assert_allclose(step_ax.lines[0].get_ydata(), np.diff(other.t))


def test_plot_command_bad_input(serial_run_dir, tmp_path, capsys):
    assert main(["plot", str(tmp_path / "missing")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert main(["plot", str(serial_run_dir), "--labels", "a", "b", "--out", str(tmp_path / "x")]) == 2
    assert "expected one label per RUN_DIR" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_plot_out_folder_can_be_redone(serial_run_dir, tmp_path):
    """A folder that ``plot --out`` creates is marked as its own, so plotting again into
    it replaces its PNGs; a plain folder's existing files are never replaced."""
    out = tmp_path / "plots"
    assert main(["plot", str(serial_run_dir), "--out", str(out)]) == 0
    assert main(["plot", str(serial_run_dir), "--out", str(out)]) == 0
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "phase.png").write_bytes(b"mine")
    assert main(["plot", str(serial_run_dir), "--out", str(plain)]) == 2
    assert (plain / "phase.png").read_bytes() == b"mine"
    assert sorted(p.name for p in plain.iterdir()) == ["phase.png"]  # nothing else written
