"""The flexible link on a rotary hub (robots/flexible_hub, docs/flexible.md): the
transmission zeros of hub torque → tip position of the linearized model against the
continuous Euler–Bernoulli beam clamped to a hub, the labelled beam modes of the
zero-dynamics helper, and a small plan with pre-actuation that the replay reproduces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import given_grid_task
from scipy.optimize import brentq

from ffplanner.analysis.replay import ReplayOptions, replay
from ffplanner.analysis.zero_dynamics import zero_dynamics
from ffplanner.model.flexible import write_flexible_link
from ffplanner.model.system import System
from ffplanner.planner import plan

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

L, MASS, EI = 1.0, 1.0, 10.0


def continuous_zeros(k: int) -> np.ndarray:
    """Zeros ±z_i [1/s] of the Euler–Bernoulli beam clamped to a hub, torque → tip
    displacement: with the tip held and the torque free, ``u(0) = 0`` and
    ``u(L) = u''(L) = u'''(L) = 0`` leave ``sinh kL + sin kL = 0``; for real ``s`` put
    ``kL = √2 a e^{iπ/4}``: ``tan a = −tanh a`` and ``z = 2 a² √(EI/(m L³))``, independent of
    the hub inertia (docs/flexible.md)."""
    a = [
        brentq(lambda x: math.sin(x) * math.cosh(x) + math.cos(x) * math.sinh(x), g - 0.6, g + 0.6)
        for g in ((i + 0.75) * math.pi for i in range(k))
    ]
    return 2.0 * np.array(a) ** 2 * math.sqrt(EI / (MASS * L**3))


def _hub(tmp_path, n, **params):
    write_flexible_link(tmp_path, n, base="hub", **params)
    return System.from_file(tmp_path / "system.yaml")


def test_reference_zeros():
    # the roots of tan a = -tanh a are half the free-free beam's beta L (4.7300, 10.9956)
    z = continuous_zeros(2)
    assert np.allclose(np.sqrt(z / (2 * math.sqrt(EI))) * 2, [4.7300, 10.9956], atol=1e-4)


@pytest.mark.parametrize("hub_inertia", [0.1, 1.0])
def test_transmission_zeros_within_one_percent(tmp_path, hub_inertia):
    system = _hub(tmp_path, 16, hub_inertia=hub_inertia, damping=0.0)
    zd = zero_dynamics(system, system.q_rest)
    modes = zd.modes()
    assert [m["label"] for m in modes[:3]] == ["beam mode 1", "beam mode 2", "beam mode 3"]
    ref = continuous_zeros(3)
    for m, z in zip(modes[:3], ref, strict=True):
        ev = np.array([complex(*e) for e in m["eigenvalues"]])
        # a real ± pair: the non-minimum-phase zero and its mirror
        assert np.allclose(ev.imag, 0, atol=1e-6 * z)
        assert np.allclose(np.sort(ev.real), [-z, z], rtol=1e-2), (ev, z)
    assert zd.is_saddle and not zd.minimum_phase


def test_zeros_converge_with_segments(tmp_path):
    ref = continuous_zeros(3)
    err = []
    for n in (8, 32):
        system = _hub(tmp_path / str(n), n, damping=0.0)
        zd = zero_dynamics(system, system.q_rest)
        err.append(np.array([m["rate"] for m in zd.modes()[:3]]) / ref - 1)
    assert np.all(np.abs(err[1]) < np.abs(err[0]) / 8)


def test_plan_and_replay_small_hub(tmp_path):
    task_path = write_flexible_link(tmp_path, 4, base="hub", damping_ratio=0.01, stroke=0.4, nodes=60)
    res = plan(given_grid_task(task_path))
    assert res.converged, res.status
    assert res.residuals["max_servo_error"] < 1e-9
    pre = res.t < 0.5 - 1e-9
    # non-minimum phase: the hub turns before the tip moves
    assert np.max(np.abs(res.u[pre, 0])) > 1e-2 * np.max(np.abs(res.u))
    assert np.allclose(res.y[pre, 0], -0.2, atol=1e-9)
    system = System.from_file(tmp_path / "system.yaml")
    rep = replay(res, system, ReplayOptions())
    assert rep.stats["outputs"]["tip"]["max"] < 5e-3
    # the beam figure's points follow the plan: the tip's world x is the output
    from ffplanner.viz.beam_plot import beam_deflection, plot_beam

    bm = beam_deflection(res, system)
    assert np.allclose(bm.points[:, -1, 0], res.y[:, 0], atol=1e-12)
    assert bm.s[-1] == pytest.approx(L) and np.all(np.diff(bm.s) > 0)
    assert np.allclose(bm.deflection[:, 0], 0, atol=1e-12)  # the clamp itself
    assert np.max(np.abs(bm.deflection[:, -1, 0])) > 1e-4  # the tip bends
    png = plot_beam(res, system, tmp_path / "beam.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
