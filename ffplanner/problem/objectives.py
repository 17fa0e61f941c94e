"""Objective terms of the optimal-control problem, Eq. (11): ``J = Σ_{k<N} h L(x_k)``.

Each term is a weighted sum of squares of node variables, which covers the paper's
``Σ h β²`` and the control effort users expect. A term says which variables it weighs
(:meth:`Objective.weights`); the transcription turns that into values, gradients and
the (diagonal) Hessian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffplanner.errors import ConfigError, UnknownNameError


class Objective:
    """Base class: ``L(x_k) = Σ_i w_i (z_i − z_i^ref)²`` over some node variables.

    :meth:`weights` returns ``(block, index, weight)`` triples: block is ``"q"`` (the
    elastic displacement from rest, tangent coordinates) or ``"u"``.
    """

    name = "objective"

    def weights(self, system) -> list[tuple[str, int, float]]:
        raise NotImplementedError

    def references(self, system) -> dict[str, float]:
        """Reference values ``z^ref`` of the joints this term weighs, by joint name [rad
        or m]; joints not listed are weighed against ``q_rest`` (passive joints: the
        spring's rest; actuated joints: Pinocchio's neutral value)."""
        return {}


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
    """``w Σ_j (q_j − q_j^ref)²`` over actuated joints [1/rad² s or 1/m² s]: a pull toward
    a reference posture that fixes the free directions of kinematically redundant
    actuation (more actuated joints than output components).

    The reference should be the posture the task means, the branch of the initial-guess
    seed: Pinocchio's neutral value (``q^ref`` when ``reference`` is ``None``) can be far
    from it, even outside a joint's range (the Panda's joint 4), and a far target, like
    the effort-optimal reconfiguration of an effort term alone, is a minimum the SQP
    reaches only by crawling (docs/any-urdf.md).

    Args:
        joints: actuated joint names (all actuated joints when ``None``).
        weight: ``w``; it must hold the redundant joints against the effort term's pull
            (docs/any-urdf.md gives measured values).
        reference: ``(joint, value)`` pairs [rad or m] of 1-DOF joints (``nq = 1``);
            joints not listed are pulled toward their neutral value.
    """

    joints: tuple[str, ...] | None = None
    weight: float = 1e-3
    reference: tuple[tuple[str, float], ...] | None = None
    name = "posture"

    def _chosen(self, system) -> list[str]:
        chosen = list(system.actuated) if self.joints is None else list(self.joints)
        for j in chosen:
            if j not in system.actuated:
                raise UnknownNameError("actuated joint", j, system.actuated, field="objective.joints")
        return chosen

    def weights(self, system):
        out = JointMotion(tuple(self._chosen(system)), self.weight).weights(system)
        self.references(system)  # the reference is checked with the weights
        return out

    def references(self, system) -> dict[str, float]:
        chosen = self._chosen(system)
        out: dict[str, float] = {}
        for j, value in self.reference or ():
            if j not in chosen:
                raise UnknownNameError("posture joint", j, chosen, field="objective.reference")
            if system.model.joints[system.model.getJointId(j)].nq != 1:
                raise ConfigError(
                    f"joint {j!r} has no single coordinate",
                    field=f"objective.reference.{j}",
                    expected="a 1-DOF joint (revolute or prismatic)",
                )
            out[j] = float(value)
        return out


OBJECTIVES: dict[str, type[Objective]] = {
    "passive_motion": PassiveMotion,
    "control_effort": ControlEffort,
    "posture": Posture,
}
