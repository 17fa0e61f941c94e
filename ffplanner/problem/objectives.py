"""Objective terms of the optimal-control problem, Eq. (11): ``J = Σ_{k<N} h L(x_k)``.

Each term is a weighted sum of squares of node variables, which covers the paper's
``Σ h β²`` and the control effort users expect. A term says which variables it weighs
(:meth:`Objective.weights`); the transcription turns that into values, gradients and
the (diagonal) Hessian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffplanner.errors import UnknownNameError


class Objective:
    """Base class: ``L(x_k) = Σ_i w_i (z_i − z_i^ref)²`` over some node variables.

    :meth:`weights` returns ``(block, index, weight)`` triples: block is ``"q"`` (the
    elastic displacement from rest, tangent coordinates) or ``"u"``.
    """

    name = "objective"

    def weights(self, system) -> list[tuple[str, int, float]]:
        raise NotImplementedError


@dataclass(frozen=True)
class PassiveMotion(Objective):
    """``w Σ_j β_j²``: motion of the passive joints away from rest (the paper's Eq. 22).

    Args:
        joints: passive joint names (all passive joints when ``None``).
        weight: ``w`` [1/rad² s or 1/m² s].
    """

    joints: tuple[str, ...] | None = None
    weight: float = 1.0
    name = "passive_motion"

    def weights(self, system):
        names = [p.name for p in system.passive]
        chosen = names if self.joints is None else list(self.joints)
        out = []
        for j in chosen:
            if j not in names:
                raise UnknownNameError("passive joint", j, names, field="objective.joints")
            jm = system.model.joints[system.model.getJointId(j)]
            out += [("q", jm.idx_v + i, self.weight) for i in range(jm.nv)]
        return out


@dataclass(frozen=True)
class ControlEffort(Objective):
    """``Σ_i w_i u_i²``: actuator effort [1/N² s].

    Args:
        weight: common weight, or per-actuator weights in ``per_actuator``.
    """

    weight: float = 1.0
    per_actuator: tuple[float, ...] | None = None
    name = "control_effort"

    def weights(self, system):
        w = (
            np.full(system.nu, self.weight)
            if self.per_actuator is None
            else np.asarray(self.per_actuator, dtype=float)
        )
        if len(w) != system.nu:
            from ffplanner.errors import ConfigError

            raise ConfigError(
                f"got {len(w)} weights",
                field="objective.per_actuator",
                expected=f"{system.nu} (one per actuator)",
            )
        return [("u", i, float(wi)) for i, wi in enumerate(w)]


@dataclass(frozen=True)
class JointMotion(Objective):
    """``w Σ_j (q_j − q_j^rest)²`` for any joints, actuated or not [1/rad² s or 1/m² s]."""

    joints: tuple[str, ...] = ()
    weight: float = 1.0
    name = "joint_motion"

    def weights(self, system):
        out = []
        for j in self.joints:
            if j not in system.joint_names:
                raise UnknownNameError("joint", j, system.joint_names, field="objective.joints")
            jm = system.model.joints[system.model.getJointId(j)]
            out += [("q", jm.idx_v + i, self.weight) for i in range(jm.nv)]
        return out


@dataclass(frozen=True)
class Posture(Objective):
    """``w Σ_j (q_j − q_j^rest)²`` over actuated joints [1/rad² s or 1/m² s]: a weak pull
    toward the neutral configuration that fixes the free directions of redundant
    actuation (``q^rest`` of an actuated joint is Pinocchio's neutral value).

    Args:
        joints: actuated joint names (all actuated joints when ``None``).
        weight: ``w``; keep it small against the other terms (1e-3 is typical).
    """

    joints: tuple[str, ...] | None = None
    weight: float = 1e-3
    name = "posture"

    def weights(self, system):
        chosen = list(system.actuated) if self.joints is None else list(self.joints)
        for j in chosen:
            if j not in system.actuated:
                raise UnknownNameError("actuated joint", j, system.actuated, field="objective.joints")
        return JointMotion(tuple(chosen), self.weight).weights(system)


OBJECTIVES: dict[str, type[Objective]] = {
    "passive_motion": PassiveMotion,
    "control_effort": ControlEffort,
    "posture": Posture,
}
