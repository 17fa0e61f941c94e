"""A robot of example-robot-data as a :class:`~ffplanner.model.system.System`, with the
system file's overlay given in Python."""

from __future__ import annotations

from pathlib import Path

from ffplanner.model import robots
from ffplanner.model.system import System


def load_system(
    name: str,
    passive: dict[str, dict],
    outputs: dict[str, dict],
    actuated: list[str] | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    base: str = "fixed",
    locked: dict[str, float] | None = None,
) -> System:
    """A :class:`ffplanner.model.system.System` for robot ``name`` with an overlay given in
    Python (the same fields as ``system.yaml``).

    Args:
        name: robot name (:func:`ffplanner.model.robots.available`).
        passive: ``{joint: {stiffness: c, damping: d, rest: q0}}``.
        outputs: ``{name: {frame: ..., components: [...], kind: ..., reference_rpy: ...}}``.
        actuated: actuated joints (default: every joint neither passive nor locked, in
            model order).
        gravity: [m/s²].
        base: ``"fixed"``, ``"free-flyer"`` or ``"planar"`` (a root joint named ``base``;
            list it in ``passive`` for a floating machine).
        locked: ``{joint: value}`` [rad or m]: joints welded at a value (Pinocchio's
            reduced model).

    Example::

        load_system("ur5", {"elbow_joint": {"stiffness": 300.0, "damping": 2.0}},
                    {"tool": {"frame": "tool0", "components": ["x", "y", "z"]}})
    """
    robots.urdf_path(name)  # an unknown name lists the valid ones
    data = {
        "name": name,
        "robot": name,
        "gravity": list(gravity),
        "base": base,
        "passive": {k: dict(v or {}) for k, v in passive.items()},
        "outputs": {k: dict(v) for k, v in outputs.items()},
    }
    if actuated is not None:
        data["actuated"] = list(actuated)
    if locked:
        data["locked"] = {k: float(v) for k, v in locked.items()}
    return System.from_dict(data, Path(f"<robot {name}>"))
