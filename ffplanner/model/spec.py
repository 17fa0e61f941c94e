"""The plain data a system is made of: named outputs and passive joints."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ffplanner.errors import ConfigError

#: output components and their row in a frame's position or rotation vector
AXES = {"x": 0, "y": 1, "z": 2}
#: planes of planar machines and the two world axes that span them
PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


@dataclass(frozen=True)
class Output:
    """A named output of a frame: components ``x``/``y``/``z`` of its origin in the world
    (``kind="position"``, [m]) or of its orientation error ``log3(R_refᵀ R)``
    (``kind="orientation"``, rotation vector [rad] in the reference frame ``R_ref``).

    Attributes:
        name: output name used by the task's paths.
        frame: Pinocchio frame name; frame_id its index.
        components: axes selected, e.g. ``("x", "y")``.
        kind: ``"position"`` or ``"orientation"``.
        reference: ``R_ref`` row-major (9 numbers) for orientation outputs.
        relative_to: another frame (``relative_id`` its index): the position
            ``R_rᵀ (p_f − p_r)`` in that frame, or the orientation ``log3(R_refᵀ R_rᵀ R_f)``.
    """

    name: str
    frame: str
    frame_id: int
    components: tuple[str, ...]
    kind: str = "position"
    reference: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    relative_to: str | None = None
    relative_id: int = -1

    @property
    def plain(self) -> bool:
        """A world-frame position (Pinocchio's kinematic Hessians and classical
        accelerations apply directly)."""
        return self.kind == "position" and self.relative_to is None

    @property
    def reference_matrix(self) -> np.ndarray:
        """``R_ref`` (3, 3) of an orientation output (row-major ``reference``)."""
        return np.asarray(self.reference, dtype=float).reshape(3, 3)

    @property
    def size(self) -> int:
        return len(self.components)

    @functools.cached_property
    def rows(self) -> list[int]:
        return [AXES[c] for c in self.components]


@dataclass(frozen=True)
class PassiveJoint:
    """An unactuated joint with a parallel spring-damper (``c`` [N m/rad or N/m],
    ``d`` [N m s/rad or N s/m], rest position ``rest`` [rad or m])."""

    name: str
    stiffness: float = 0.0
    damping: float = 0.0
    rest: float = 0.0

    def __post_init__(self) -> None:
        for key in ("stiffness", "damping", "rest"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"got {value!r}", field=f"passive.{self.name}.{key}", expected="a number")
            if key != "rest" and value < 0:
                raise ConfigError(
                    f"got {value!r}", field=f"passive.{self.name}.{key}", expected="a number >= 0"
                )
