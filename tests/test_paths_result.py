"""Paths and time laws; the result object's save/load, sample and atomic run folder."""

import json

import numpy as np
import pytest

import ffplanner
from ffplanner.problem.paths import Arc, Horizon, Line, Quintic, Reference, Septic


@pytest.mark.parametrize("law", [Quintic(), Septic()])
def test_time_law_rest_to_rest(law):
    s, ds, dds = law(np.array([0.0, 1.0]))
    assert np.allclose(s, [0, 1]) and np.allclose(ds, 0) and np.allclose(dds, 0)
    tau = np.linspace(0.01, 0.99, 50)
    s, ds, dds = law(tau)
    eps = 1e-6
    assert np.allclose(ds, (law(tau + eps)[0] - law(tau - eps)[0]) / (2 * eps), atol=1e-7)
    assert np.allclose(dds, (law(tau + eps)[1] - law(tau - eps)[1]) / (2 * eps), atol=1e-6)
    assert np.all(np.diff(s) > 0)


def test_quintic_coefficients():
    tau = np.linspace(0, 1, 11)
    assert np.allclose(Quintic()(tau)[0], 10 * tau**3 - 15 * tau**4 + 6 * tau**5)


def test_reference_derivatives_and_padding():
    hz = Horizon(0.2, 1.5, 0.3, 101)
    ref = Reference([Line((-1.0,), (1.0,)), Arc((0.0, -1.5), 1.0, 180.0, 0.0)], Quintic(), hz)
    t = np.linspace(0.0, 2.0, 401)
    y, yd, ydd = ref(t)
    eps = 1e-6
    yp, ydp, _ = ref(t + eps)
    ym, ydm, _ = ref(t - eps)
    inside = (t > 0.2 + 1e-3) & (t < 1.7 - 1e-3)
    assert np.allclose(yd[inside], ((yp - ym) / (2 * eps))[inside], atol=1e-6)
    assert np.allclose(ydd[inside], ((ydp - ydm) / (2 * eps))[inside], atol=1e-5)
    held = (t <= 0.2) | (t >= 1.7)
    assert np.all(yd[held] == 0) and np.all(ydd[held] == 0)
    assert np.allclose(y[t <= 0.2], [-1, -1, -1.5]) and np.allclose(y[t >= 1.7], [1, 1, -1.5])
    assert hz.step == pytest.approx(0.02)


def test_result_save_load_roundtrip(serial_result, tmp_path):
    p = tmp_path / "result.npz"
    serial_result.save(p)
    r = ffplanner.Result.load(p)
    for name in ("t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des"):
        assert np.array_equal(getattr(r, name), getattr(serial_result, name))
    assert r.status is serial_result.status and r.iterations == serial_result.iterations
    assert r.history == serial_result.history
    assert r.summary() == serial_result.summary()
    with np.load(p, allow_pickle=False) as z:  # readable without pickle
        assert set(z.files) >= {"t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des"}


def test_sample(serial_result):
    r = serial_result
    s = r.sample(r.t)
    assert np.allclose(s["q"], r.q) and np.allclose(s["u"], r.u) and np.allclose(s["v"], r.v)
    mid = 0.5 * (r.t[10] + r.t[11])
    sm = r.sample(mid)
    assert np.all(
        (np.minimum(r.u[10], r.u[11]) <= sm["u"][0] + 1e-12)
        & (sm["u"][0] <= np.maximum(r.u[10], r.u[11]) + 1e-12)
    )
    # Hermite q is closer to the path than linear interpolation would be
    sys = ffplanner.System.from_file(__import__("factories").SERIAL_SYSTEM)
    t = np.linspace(0.3, 1.6, 37)
    err = np.abs(np.array([sys.output(q) for q in r.sample(t)["q"]]) - r.sample(t)["y_des"]).max()
    assert err < 5e-3


def test_write_run_is_atomic(serial_result, tmp_path):
    out = tmp_path / "run"

    def broken(folder, result):
        (folder / "partial.png").write_bytes(b"x")
        raise RuntimeError("plot failed")

    with pytest.raises(RuntimeError):
        ffplanner.write_run(serial_result, out, extras=broken)
    assert not out.exists() and list(tmp_path.iterdir()) == []
    ffplanner.write_run(serial_result, out)
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "objective",
        "iterations",
        "converged",
        "status",
        "max_servo_error",
        "max_dynamics_residual",
        "solve_time_s",
        "setup_time_s",
        "nodes",
        "rho_inf",
        "h",
        "max_constraint_violation",
        "versions",
    ):
        assert key in summary, key
    # a failing rewrite leaves the previous complete folder in place
    with pytest.raises(RuntimeError):
        ffplanner.write_run(serial_result, out, extras=broken)
    assert (out / "summary.json").is_file() and not (out / "partial.png").exists()
