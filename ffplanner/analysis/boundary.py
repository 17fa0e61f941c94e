"""How a plan starts and ends: a note when it leaves a resting start moving.

Without ``rest`` rows the first state is free, and under gravity the optimizer uses it:
the elastic joints' objective weighs their displacement from the spring's rest, so a
first state off the static equilibrium, moving, buys a smaller deflection for a few
nodes (docs/any-urdf.md, "Arms of example-robot-data").
"""

from __future__ import annotations

import numpy as np

from ffplanner.problem.limits import Rest
from ffplanner.run.result import Result

#: a first velocity above this [rad/s or m/s] is "moving"
MOVING = 1e-3


def moving_start(result: Result, rest: Rest, gravity: np.ndarray) -> str | None:
    """A sentence when the plan's first state moves although its outputs start at rest
    (the first two nodes' desired outputs equal: a pre-actuation phase), gravity loads
    the machine (``gravity`` [m/s²]; without it a small first velocity is the bounded
    inverse's pre-actuation, as on the paper's serial machine) and the task has no
    ``rest.start`` row; else ``None``."""
    if rest.start or not np.any(gravity) or len(result.t) < 2:
        return None
    if not np.allclose(result.y_des[0], result.y_des[1], atol=1e-12):
        return None
    v0 = np.abs(result.v[0])
    k = int(np.argmax(v0))
    if v0[k] <= MOVING:
        return None
    return (
        f"the plan starts moving ({result.coordinate_names[k]} at {v0[k]:.3g} rad/s or m/s at t = 0) "
        "although the path starts at rest: the first state is free; add "
        "'rest: {start: all}' to the task to start at rest in the static equilibrium "
        "(and 'end: passive' when the zero dynamics at the end has an unstable mode)"
    )
