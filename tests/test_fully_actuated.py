"""A fully actuated variant: the planned u must equal Pinocchio's RNEA (+ spring-damper)
along the discretized path, computed independently node by node."""

import numpy as np
import pinocchio as pin
from factories import serial_task

import ffplanner
from ffplanner.problem.objectives import ControlEffort, JointMotion
from ffplanner.transcription.guess import rigid_guess


def test_fully_actuated_u_equals_rnea(serial_system):
    task = serial_task()
    full = serial_system.with_actuated(["joint3"])
    assert full.nu == full.nv == 4
    problem = ffplanner.Problem(
        full, task.problem.reference, [JointMotion(("joint3",)), ControlEffort(1e-6)], task.problem.seed
    )
    nlp = ffplanner.build(problem, task.transcription)
    # start from the rigid guess of the underactuated machine (joint 3 at rest)
    z = _rigid_start(task)
    U = np.array([full.inverse_dynamics(q, v, a) for q, v, a in zip(z["q"], z["v"], z["qdd"], strict=True)])
    x0 = nlp.join(z["q"], z["v"], z["qdd"], z["a"], z["lam"], U)
    res = ffplanner.solve(nlp, x0, task.solver)
    assert res.converged, res.status
    r = nlp.split(res.x)
    model = pin.buildModelFromUrdf(full.urdf)
    model.gravity.linear = np.zeros(3)
    data = model.createData()
    K = np.array([0, 0, 0, 50.0])
    D = np.array([0, 0, 0, 0.25])
    for k in range(nlp.N):
        tau = pin.rnea(model, data, r["q"][k], r["v"][k], r["qdd"][k]) + K * r["q"][k] + D * r["v"][k]
        assert np.allclose(r["u"][k], tau, atol=1e-8), k
    y = np.array([full.output(q) for q in r["q"]])
    assert np.max(np.abs(y - nlp.y_des)) < 1e-9


def _rigid_start(task):
    under = ffplanner.build(task.problem, task.transcription)
    return under.split(rigid_guess(under, task.problem.seed))
