"""How far the task's motion bends the elastic joints: a check before the solve.

The rigid guess moves the machine along the path with its passive joints at rest. The
generalized force an elastic joint would need to stay at rest there, beyond the static
one at the same configuration (gravity, springs), is the motion's inertial load::

    τ_dyn(t) = RNEA(q, v, qdd) − RNEA(q, 0, 0)        [N m or N]

and ``δ = |τ_dyn| / c`` [rad or m], with ``c`` the joint's stiffness, the deflection its
spring would take under that load quasi-statically. For the same path in a motion of
``T`` seconds the inertial loads scale with ``1 / T²`` (velocities with ``1 / T``,
accelerations with ``1 / T²``), so ``T √(δ / δ_ok)`` is the motion that brings the
largest deflection down to ``δ_ok``.

It is only an indicator: the bounded inverse does not keep the joints at rest, and it
may bend them more or less. Of the planar elastic chains planned with default settings,
the three the SQP failed on had 0.29, 0.54 and 0.89 rad; of those that converged, the
8-link chain with c = 5 N m/rad (at the edge) had 0.40 rad and every other one at most
0.10 rad; the serial reference has 0.24 rad (docs/accuracy.md, "Large deflections").
Above :data:`LARGE_DEFLECTION` the plan is far from the rigid motion, the servo
constraints are strongly nonlinear, and the control a path needs grows much faster than
the path: a warning, not a failure.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

_log = logging.getLogger(__name__)

#: the quasi-static deflection [rad or m] above which :func:`check_deflection` warns
LARGE_DEFLECTION = 0.25
#: nodes evaluated at most (a stride over finer grids: the loads are smooth in time)
MAX_NODES = 256


@dataclass(frozen=True)
class Deflection:
    """The largest quasi-static deflection of an elastic joint under the rigid motion.

    Attributes:
        joint: the coordinate's name (:attr:`System.coordinate_names`).
        value: ``|τ_dyn| / c`` [``unit``].
        unit: ``"rad"``, or ``"m"`` for a prismatic joint.
        time: when [s].
        stiffness: the joint's ``c`` [N m/rad or N/m].
        motion: the task's motion duration [s].
    """

    joint: str
    value: float
    unit: str
    time: float
    stiffness: float
    motion: float

    @property
    def large(self) -> bool:
        return self.value > LARGE_DEFLECTION

    def motion_for(self, target: float = LARGE_DEFLECTION) -> float:
        """The motion duration [s] whose rigid motion bends the joint by ``target``."""
        return self.motion * math.sqrt(self.value / target)

    def note(self) -> str:
        """One sentence for warnings and failure reasons."""
        return (
            f"the rigid motion's inertial loads would bend {self.joint} by {self.value:.3g} {self.unit} "
            f"(quasi-static, load / stiffness {self.stiffness:g}, at t = {self.time:.4g} s), "
            f"above {LARGE_DEFLECTION:g} {self.unit}: the bounded inverse is then far from the rigid motion "
            f"and strongly nonlinear, and the SQP may not find it; the loads scale with "
            f"1/T², so a motion of {self.motion_for():.3g} s (now {self.motion:.3g} s) or a "
            f"shorter path keeps it at {LARGE_DEFLECTION:g} {self.unit}"
        )

    def as_dict(self) -> dict:
        return {
            "joint": self.joint,
            "value": self.value,
            "unit": self.unit,
            "time": self.time,
            "stiffness": self.stiffness,
            "motion": self.motion,
            "limit": LARGE_DEFLECTION,
        }


def deflection(nlp, x0: np.ndarray) -> Deflection | None:
    """The largest quasi-static deflection along the rigid guess ``x0`` of ``nlp``, over
    the nodes that move (at most :data:`MAX_NODES` of them, evenly strided); ``None``
    without elastic joints or without motion."""
    system = nlp.system
    elastic = np.flatnonzero(np.asarray(system.K) > 0)
    z = nlp.split(x0)
    moving = np.flatnonzero(np.any(z["v"] != 0, axis=1) | np.any(z["qdd"] != 0, axis=1))
    if len(elastic) == 0 or len(moving) == 0:
        return None
    nodes = moving[:: -(-len(moving) // MAX_NODES)]
    model, data = system.model, system.data
    load = np.array(
        [
            pin.rnea(model, data, z["q"][k], z["v"][k], z["qdd"][k])[elastic]
            - pin.computeGeneralizedGravity(model, data, z["q"][k])[elastic]
            for k in nodes
        ]
    )
    defl = np.abs(load) / np.asarray(system.K)[elastic]
    k, j = np.unravel_index(int(np.argmax(defl)), defl.shape)
    return Deflection(
        joint=system.coordinate_names[elastic[j]],
        value=float(defl[k, j]),
        unit=_unit(model, int(elastic[j])),
        time=float(nlp.t[nodes[k]]),
        stiffness=float(system.K[elastic[j]]),
        motion=float(nlp.horizon.motion),
    )


def check_deflection(nlp, x0: np.ndarray) -> Deflection | None:
    """:func:`deflection`, with a warning when it is :attr:`Deflection.large`."""
    d = deflection(nlp, x0)
    if d is not None and d.large:
        _log.warning("%s (docs/accuracy.md, 'Large deflections')", d.note())
    return d


def _unit(model, iv: int) -> str:
    """The unit of velocity coordinate ``iv``'s displacement in the Pinocchio ``model``:
    ``"m"`` for a translation (prismatic joints, a planar or free-flyer joint's first
    coordinates), else ``"rad"``."""
    for jm in model.joints[1:]:
        if jm.idx_v <= iv < jm.idx_v + jm.nv:
            name = jm.shortname()
            if name in ("JointModelPlanar", "JointModelFreeFlyer"):  # translations first
                return "m" if iv - jm.idx_v < (2 if name == "JointModelPlanar" else 3) else "rad"
            return "m" if name.startswith("JointModelP") else "rad"
    return "rad"
