"""Non-minimum-phase evidence: the classical forward servo-constraint integration diverges
on the serial machine with the tip as output, tracks on a minimum-phase variant, and the
planner stays bounded on the same task."""

import numpy as np
from factories import serial_task

import ffplanner
from ffplanner.analysis.servo_ivp import integrate_servo
from ffplanner.model.spec import Output
from ffplanner.model.system import System
from ffplanner.problem.paths import Line, Quintic, Reference
from ffplanner.transcription.guess import rigid_guess


def _start(task):
    nlp = ffplanner.build(task.problem, task.transcription)
    return nlp.split(rigid_guess(nlp, task.problem.seed))["q"][0]


def test_classical_method_diverges_on_serial_machine(serial_result):
    task = serial_task()
    r = integrate_servo(task.problem.system, task.problem.reference, _start(task))
    assert r.diverged
    assert r.time < 1.7  # before the end of the motion
    # at rest during the pre-actuation phase (the classical inverse is causal) ...
    assert np.abs(r.q[r.t < 0.19, 3]).max() < 1e-9
    # ... then β blows up well beyond what the bounded (planned) inverse needs
    assert np.abs(r.q[:, 3]).max() > 3 * np.abs(serial_result.beta).max() or "Newton" in r.reason


def test_classical_method_tracks_minimum_phase_variant():
    """Outputs cart x and the pivot of the passive arm: its internal dynamics is the damped
    spring pendulum, which is stable (minimum phase)."""
    task = serial_task()
    s = task.problem.system
    outs = [
        Output("cart", "cart", s.model.getFrameId("cart"), ("x",)),
        Output("pivot", "arm3", s.model.getFrameId("arm3"), ("x", "y")),
    ]
    sm = System(s.model, s.actuated, s.passive, outs, gravity=np.zeros(3))
    q0 = _start(task)
    p0 = sm.output(q0)
    ref = Reference(
        [Line((p0[0],), (p0[0] + 1.0,)), Line((p0[1], p0[2]), (p0[1] + 1.0, p0[2] + 0.3))],
        Quintic(),
        task.problem.reference.horizon,
    )
    r = integrate_servo(sm, ref, q0)
    assert not r.diverged, r.reason
    y = np.array([sm.output(q) for q in r.q])
    assert np.max(np.abs(y - ref(r.t)[0])) < 1e-8
    assert np.abs(r.q[:, 3]).max() < 0.3
