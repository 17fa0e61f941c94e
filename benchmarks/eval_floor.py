#!/usr/bin/env python3
"""What one constraint + Jacobian evaluation costs in ffplanner's transcription against
the bare Pinocchio calls it needs, per node (serial task). Tells the owner of
transcription.py / system.py how much the per-node Python layer costs.

    python3 -m benchmarks.eval_floor [--nodes 100] [--repeats 20]
"""

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from benchmarks.common import SERIAL_TASK
from ffplanner.problem.task import load_task
from ffplanner.transcription.guess import rigid_guess
from ffplanner.transcription.nlp import transcribe

ap = argparse.ArgumentParser()
ap.add_argument("--nodes", type=int, default=100)
ap.add_argument("--repeats", type=int, default=20)
a = ap.parse_args()
task = load_task(SERIAL_TASK).override(tol=0, nodes=a.nodes)
nlp = transcribe(task.problem, task.transcription)
x = rigid_guess(nlp, task.problem.seed)
sys_ = nlp.system
model, data = sys_.model, sys_.data
z = nlp.split(x)
Q, V, QDD = (np.ascontiguousarray(z[k]) for k in ("q", "v", "qdd"))
fids = [o.frame_id for o in sys_.outputs]


def med(f) -> float:
    ts = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bare() -> None:
    for k in range(a.nodes):
        pin.rnea(model, data, Q[k], V[k], QDD[k])
        pin.computeRNEADerivatives(model, data, Q[k], V[k], QDD[k])
        pin.computeJointJacobians(model, data, Q[k])
        pin.updateFramePlacements(model, data)
        for f in fids:
            pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)


rows = {
    "nlp.constraints_and_jacobian": med(lambda: nlp.constraints_and_jacobian(x)),
    "nlp.constraints": med(lambda: nlp.constraints(x)),
    "bare Pinocchio calls (rnea, RNEA derivatives, joint Jacobians, frame Jacobians)": med(bare),
}
for name, t in rows.items():
    print(f"{name:80s} {t * 1e3:7.2f} ms  {t / a.nodes * 1e6:6.1f} us/node")
