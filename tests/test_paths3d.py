"""3-D paths: waypoint spline, 3-D arc, CSV samples (path parameter or time), their
derivatives through the reference, task parsing and a solve with them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from factories import given_grid_task

from ffplanner.errors import ConfigError
from ffplanner.planner import plan
from ffplanner.problem.paths import Arc3, Horizon, Line, Quintic, Reference, Samples, Spline

ROOT = Path(__file__).resolve().parents[1]
SERIAL = ROOT / "robots" / "serial_cart"

PTS = [(0.0, 0.0, 0.0), (0.1, 0.05, 0.0), (0.2, 0.0, 0.05), (0.25, -0.05, 0.1)]


def _fd_path(path, s, eps=1e-6):
    p1, _, _ = path.evaluate(s + eps)
    p0, _, _ = path.evaluate(s - eps)
    d1 = path.evaluate(s + eps)[1]
    d0 = path.evaluate(s - eps)[1]
    return (p1 - p0) / (2 * eps), (d1 - d0) / (2 * eps)


@pytest.mark.parametrize(
    "path",
    [
        Spline(PTS),
        Spline(PTS, bc="not-a-knot"),
        Arc3((0.1, 0.2, 0.3), 0.15, 10.0, 200.0, ((1.0, 0.0, 0.0), (0.3, 1.0, 1.0))),
    ],
)
def test_path_derivatives(path):
    s = np.linspace(0.05, 0.95, 7)
    _, dp, ddp = path.evaluate(s)
    fd1, fd2 = _fd_path(path, s)
    assert np.allclose(dp, fd1, atol=1e-6)
    assert np.allclose(ddp, fd2, atol=1e-5)


def test_spline_through_waypoints_and_c2():
    sp = Spline(PTS)
    p, _, _ = sp.evaluate(sp.knots)
    assert np.allclose(p, PTS, atol=1e-14)
    assert sp.knots[0] == 0 and sp.knots[-1] == 1
    for k in sp.knots[1:-1]:  # second derivative continuous at interior knots
        assert np.allclose(
            sp.evaluate(np.array([k - 1e-9]))[2], sp.evaluate(np.array([k + 1e-9]))[2], atol=1e-5
        )


def test_arc3_geometry():
    arc = Arc3((0.1, 0.2, 0.3), 0.15, 0.0, 90.0, ((0.0, 0.0, 2.0), (1.0, 0.0, 1.0)))
    p, _, _ = arc.evaluate(np.linspace(0, 1, 11))
    c = np.array([0.1, 0.2, 0.3])
    assert np.allclose(np.linalg.norm(p - c, axis=1), 0.15)
    assert np.allclose(p[:, 1], 0.2)  # stays in the x-z plane through c
    assert np.allclose(p[0], c + [0, 0, 0.15]) and np.allclose(p[-1], c + [0.15, 0, 0])


def test_reference_derivatives_with_samples_in_time():
    hz = Horizon(0.2, 1.0, 0.3, 50)
    ts = np.linspace(0.0, 1.0, 21)
    table = np.c_[ts, np.sin(np.pi * ts) ** 2, ts**3 * (1 - ts) ** 3]
    samples = Samples(table, timing="time")
    ref = Reference([samples, Spline(PTS), Line((0.0,), (1.0,))], Quintic(), hz)
    t = np.linspace(0.25, 1.15, 9)
    y, yd, ydd = ref(t)
    eps = 1e-6
    fd1 = (ref(t + eps)[0] - ref(t - eps)[0]) / (2 * eps)
    fd2 = (ref(t + eps)[1] - ref(t - eps)[1]) / (2 * eps)
    assert np.allclose(yd, fd1, atol=1e-6) and np.allclose(ydd, fd2, atol=1e-4)
    # samples in time: y_d(pre + t_i) = the sampled values, no time law
    y_s = ref(0.2 + ts)[0][:, :2]
    assert np.allclose(y_s, table[:, 1:], atol=1e-12)
    # held before and after the motion
    assert np.allclose(ref(np.array([0.0, 0.1]))[0], ref(np.array([0.2]))[0])


def test_timed_samples_must_span_the_motion():
    with pytest.raises(ConfigError, match="span"):
        Reference(
            [Samples(np.c_[[0.0, 0.5, 0.8], [0.0, 1.0, 2.0]], timing="time")],
            Quintic(),
            Horizon(0.1, 1.0, 0.1, 10),
        )


def _task(tmp_path, tip: str, cart: str, csv: str | None = None) -> Path:
    text = (SERIAL / "task.yaml").read_text()
    text = text.replace("system: system.yaml", f"system: {SERIAL / 'system.yaml'}")
    lines = [ln for ln in text.splitlines() if not ln.strip().startswith(("cart:", "tip:"))]
    i = lines.index("paths:")
    lines[i + 1 : i + 1] = [f"  cart: {cart}", f"  tip: {tip}"]
    p = tmp_path / "task.yaml"
    p.write_text("\n".join(lines) + "\n")
    if csv is not None:
        (tmp_path / "cart.csv").write_text(csv)
    return p


def test_task_with_spline_and_csv_solves(tmp_path):
    # tip: spline through points of the upper half circle; cart: CSV samples of a line
    phi = np.radians([180.0, 135.0, 90.0, 45.0, 0.0])
    pts = [[round(float(np.cos(a)), 6), round(float(-1.5 + np.sin(a)), 6)] for a in phi]
    csv = "# s, x\ns,x\n" + "".join(f"{s},{-1 + 2 * s}\n" for s in np.linspace(0, 1, 5))
    p = _task(tmp_path, "{type: spline, points: " + str(pts) + "}", "{type: csv, file: cart.csv}", csv)
    task = given_grid_task(p).override(nodes=40)
    assert isinstance(task.problem.reference.paths[0], Samples)
    assert isinstance(task.problem.reference.paths[1], Spline)
    r = plan(task)
    assert r.converged
    assert r.residuals["max_servo_error"] <= 1e-9
    assert np.allclose(r.y_des[0], [-1.0, -1.0, -1.5]) and np.allclose(r.y_des[-1], [1.0, 1.0, -1.5])


@pytest.mark.parametrize(
    "tip, cart, csv, words",
    [
        (
            "{type: spline, points: [[0, 1], [1, 2, 3]]}",
            "{type: line, start: [-1], end: [1]}",
            None,
            ["paths.tip.points[1]", "2 numbers"],
        ),
        (
            "{type: spline, points: [[0, 1]]}",
            "{type: line, start: [-1], end: [1]}",
            None,
            ["paths.tip.points", "at least 2"],
        ),
        (
            "{type: spline, points: [[0, 1], [0, 1]]}",
            "{type: line, start: [-1], end: [1]}",
            None,
            ["paths.tip.points", "coincide"],
        ),
        (
            "{type: arc, center: [0, 0], radius: 1, start_angle: 0, end_angle: 90}",
            "{type: csv, file: nope.csv}",
            None,
            ["nope.csv", "not found"],
        ),
        (
            "{type: arc, center: [0, 0], radius: 1, start_angle: 0, end_angle: 90}",
            "{type: csv, file: cart.csv}",
            "0,1,2\n1,2,3\n",
            ["value column", "paths.cart"],
        ),
        (
            "{type: arc, center: [0, 0], radius: 1, start_angle: 0, end_angle: 90}",
            "{type: csv, file: cart.csv}",
            "0,1\n1,x\n",
            ["line 2", "not numbers"],
        ),
    ],
)
def test_bad_paths(tmp_path, tip, cart, csv, words):
    p = _task(tmp_path, tip, cart, csv)
    with pytest.raises(ConfigError) as err:
        given_grid_task(p)
    for w in words:
        assert w in str(err.value)
