"""The rigid motion's quasi-static elastic deflection (ffplanner.analysis.deflection):
against the closed form of a two-link chain, its 1/T² law, gravity left out, and the
warning on a soft, fast chain."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from chain_factory import Chain, write_chain

import ffplanner
from ffplanner.analysis.deflection import LARGE_DEFLECTION, deflection
from ffplanner.analysis.refine_reasons import deflection_note
from ffplanner.analysis.zero_dynamics import check_horizon
from ffplanner.planner import build
from ffplanner.problem.paths import Horizon
from ffplanner.transcription.guess import rigid_guess

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def _nlp(task, motion: float | None = None, nodes: int = 40):
    ref = task.problem.reference
    hz = ref.horizon
    short = Horizon(hz.pre, hz.motion if motion is None else motion, hz.post, nodes)
    problem = replace(task.problem, reference=type(ref)(ref.paths, ref.law, short))
    nlp = build(problem, task.transcription)
    return nlp, rigid_guess(nlp, problem.seed)


@pytest.fixture(scope="module")
def two_links(tmp_path_factory):
    ch = Chain(2, stiffness=20.0, damping=0.05, line=0.1, motion=1.0)
    return ch, ffplanner.load_task(write_chain(tmp_path_factory.mktemp("two"), ch))


def test_two_links_closed_form(two_links):
    """Joint 2 held at rest: its load is (I₂ + m lc² + m l lc) q̈₁ (the centrifugal term
    m l lc sin q₂ q̇₁² vanishes at q₂ = 0), over its stiffness."""
    ch, task = two_links
    nlp, x0 = _nlp(task)
    z = nlp.split(x0)
    assert np.all(z["q"][:, 1] == 0) and np.all(z["qdd"][:, 1] == 0)  # the rigid guess
    m, ell = ch.mass, ch.length
    lc, inertia = ell / 2, m * ell**2 / 12
    expected = np.abs((inertia + m * lc**2 + m * ell * lc) * z["qdd"][:, 0]) / ch.stiffness
    d = deflection(nlp, x0)
    assert d.joint == "joint2" and d.unit == "rad"
    assert d.value == pytest.approx(expected.max(), rel=1e-9)
    assert d.time == nlp.t[int(np.argmax(expected))]


def test_inverse_square_law(two_links):
    """The same task in twice the time (every phase and the grid stretched) bends a
    quarter as much: the same configurations, half the velocities, a quarter of the
    accelerations at every node. ``motion_for`` inverts it."""
    _, task = two_links
    ref = task.problem.reference
    hz = ref.horizon
    values = []
    for k in (1.0, 2.0):
        stretched = Horizon(k * hz.pre, k * hz.motion, k * hz.post, 40)
        problem = replace(task.problem, reference=type(ref)(ref.paths, ref.law, stretched))
        nlp = build(problem, task.transcription)
        values.append(deflection(nlp, rigid_guess(nlp, problem.seed)))
    assert values[1].value == pytest.approx(values[0].value / 4, rel=1e-9)
    assert values[0].motion_for(values[1].value) == pytest.approx(2 * hz.motion, rel=1e-9)


def test_static_load_left_out(tmp_path):
    """Gravity in the chain's plane loads joint 2 statically, far more than the motion
    does (9x); the indicator is the motion's part only (the rigid guess settles the springs
    under gravity, so the configurations, and the value, move a little)."""
    ch = Chain(3, stiffness=30.0, damping=0.05, line=0.15, motion=0.8)
    flat = ffplanner.load_task(write_chain(tmp_path / "flat", ch))
    path = write_chain(tmp_path / "vertical", ch)
    system = path.parent / "system.yaml"
    system.write_text(system.read_text().replace("gravity: [0.0, 0.0, 0.0]", "gravity: [0.0, -9.81, 0.0]"))
    vertical = ffplanner.load_task(path)
    nlp, x0 = _nlp(vertical)
    z, s = nlp.split(x0), nlp.system
    static = max(abs(pin.computeGeneralizedGravity(s.model, s.data, q)[1]) for q in z["q"]) / ch.stiffness
    a, b = deflection(*_nlp(flat)), deflection(nlp, x0)
    assert static > 5 * a.value  # the premise: left in, the static load would dominate
    assert b.value == pytest.approx(a.value, rel=0.02) and b.joint == a.joint


def test_soft_fast_chain_warned(tmp_path, caplog):
    """A 6-link chain with c = 5 N m/rad on a 0.3 m line in 0.6 s (every refined level
    failed, docs/accuracy.md) is warned about, with a motion that keeps the indicator at
    the limit; the 7-link chain of robots/ is not, and its failure note is empty."""
    soft = ffplanner.load_task(write_chain(tmp_path / "soft", Chain(6, 5.0, 0.005, line=0.3, motion=0.6)))
    nlp, x0 = _nlp(soft, nodes=60)
    with caplog.at_level(logging.WARNING, logger="ffplanner.analysis.deflection"):
        advice = check_horizon(nlp, x0)
    d = advice.deflection
    assert d.large and d.value > 2 * LARGE_DEFLECTION
    warned = [r.getMessage() for r in caplog.records if r.name == "ffplanner.analysis.deflection"]
    assert len(warned) == 1 and f"{d.motion_for():.3g} s (now 0.6 s)" in warned[0]
    assert deflection_note(advice).startswith("; the rigid motion's inertial loads would bend joint")

    chain7 = ffplanner.load_task(ROBOTS / "chain7_elastic" / "task.yaml")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="ffplanner.analysis.deflection"):
        advice7 = check_horizon(*_nlp(chain7))
    assert not advice7.deflection.large and deflection_note(advice7) == ""
    assert not [r for r in caplog.records if r.name == "ffplanner.analysis.deflection"]


def test_not_on_a_warm_start(two_links):
    """A warm start's plan is not the rigid motion: the advice it gets has no deflection."""
    _, task = two_links
    nlp, x0 = _nlp(task)
    assert check_horizon(nlp, x0).deflection is not None
    assert check_horizon(nlp, x0, rigid=False).deflection is None
