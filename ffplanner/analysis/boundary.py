"""How a plan starts and ends: a note when it leaves a resting start moving, or ends a
resting path with its elastic joints moving.

Without ``rest`` rows the first state is free, and under gravity the optimizer uses it:
the elastic joints' objective weighs their displacement from the spring's rest, so a
first state off the static equilibrium, moving, buys a smaller deflection for a few
nodes (docs/any-urdf.md, "Arms of example-robot-data"). The last state is free too:
where the zero dynamics at the end has a fast unstable mode, letting it grow over the
last few nodes costs the objective little, and after the horizon, with the outputs
held, that mode runs away (docs/any-urdf.md, "How a plan ends").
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


#: the passive speed at the last node at least this multiple of the one two nodes
#: before: "growing" (an unstable mode; a decaying post-actuation shrinks instead)
GROWING = 2.0
#: ... and at least this share of the plan's largest passive speed: "moving" (the
#: paper's serial machine ends at 2e-3 rad/s, under 1 % of its motion's speeds: the
#: truncated post-actuation; the UR5 default task at 3.3 rad/s, its largest)
END_SHARE = 0.05


def moving_end(result: Result, rest: Rest, passive: np.ndarray, unstable_rate: float | None) -> str | None:
    """A sentence when the plan's last state has a passive joint (``passive``: their
    velocity indices) moving faster than ``MOVING`` and than ``END_SHARE`` of the largest
    passive speed of the plan, although its outputs end at rest (the last two nodes'
    desired outputs equal: a post-actuation phase), the task has no ``rest.end`` row and
    the zero dynamics at the end has an unstable mode (``unstable_rate`` [1/s], its
    largest growth rate; ``zero_dynamics.unstable_end_rate``). Where it has none the
    motion decays after the horizon, and rest rows there would be nearly singular
    (docs/any-urdf.md): no note. Else ``None``."""
    if rest.end or len(passive) == 0 or len(result.t) < 3 or not unstable_rate:
        return None
    if not np.allclose(result.y_des[-1], result.y_des[-2], atol=1e-12):
        return None
    speed = np.abs(result.v[:, passive])
    j = int(np.argmax(speed[-1]))
    last, before = float(speed[-1, j]), float(speed[-3, j])
    if last <= max(MOVING, END_SHARE * float(speed.max())):
        return None
    name = result.coordinate_names[int(passive[j])]
    what = f"the plan ends moving ({name} at {last:.3g} rad/s or m/s at t = {result.t[-1]:.4g} s"
    if last >= GROWING * before:
        rate = np.log(last / max(before, 1e-300)) / (result.t[-1] - result.t[-3])
        what += f", growing at {rate:.3g} 1/s over the last two steps"
    return (
        what + ") although the path ends at rest: the last state is free, and the zero "
        f"dynamics at the end has an unstable mode ({unstable_rate:.3g} 1/s), so after the "
        "horizon, with the outputs held, that motion grows; add 'rest: {end: passive}' to "
        "the task to end with the elastic joints at rest"
    )
