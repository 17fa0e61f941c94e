"""A URDF into a Pinocchio model: checked first, with an optional root joint, and with
joints locked at a value."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from ffplanner.errors import ModelError
from ffplanner.model import model_check


def frame_id(model: pin.Model, name: str) -> int:
    """The index of frame ``name``; when a URDF gives a link and a joint the same name
    (example-robot-data's z1 and so100 do), the link's frame (``BODY``), which is what a
    system file's ``frame:`` names, then an operational frame, then the joint's."""
    for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
        if model.existFrame(name, kind):
            return int(model.getFrameId(name, kind))
    return int(model.getFrameId(name))


def validate_urdf(path: Path) -> None:
    """Check the URDF before Pinocchio sees it, so a bad file gets a clear message."""
    if not path.is_file():
        raise ModelError("URDF file not found", file=path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"malformed URDF (XML error: {exc})", file=path) from None
    if root.tag != "robot":
        raise ModelError(f"not a URDF: the root element is <{root.tag}>, expected <robot>", file=path)
    links = {link.get("name") for link in root.findall("link")}
    if not links:
        raise ModelError("malformed URDF: no <link> element", file=path)
    for joint in root.findall("joint"):
        name = joint.get("name")
        jtype = joint.get("type")
        if jtype not in ("fixed", "revolute", "continuous", "prismatic", "floating", "planar"):
            raise ModelError(f"malformed URDF: joint '{name}' has type '{jtype}'", file=path)
        for tag in ("parent", "child"):
            el = joint.find(tag)
            if el is None or el.get("link") not in links:
                raise ModelError(
                    f"malformed URDF: joint '{name}' has no valid <{tag} link=...> "
                    f"(links: {', '.join(sorted(n for n in links if n))})",
                    file=path,
                )
    try:
        import yourdfpy

        yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises many types on bad input
        raise ModelError(f"malformed URDF: {type(exc).__name__}: {exc}", file=path) from None


#: root joints a system file may put under the URDF's root link (``base:``)
BASES = ("fixed", "free-flyer", "planar")


def build_model(urdf: Path, package_dirs: list[str] | None = None, base: str = "fixed") -> pin.Model:
    """The Pinocchio model of ``urdf``; ``base`` adds a root joint named ``base``:
    ``"free-flyer"`` (nq = 7, nv = 6: position + unit quaternion) or ``"planar"``
    (nq = 4, nv = 3: x, y, cos θ, sin θ, in the x-y plane)."""
    if urdf.is_file():  # physics first: urdfdom reads mass="nan" as 0 and goes on
        model_check.check_urdf(urdf)
    validate_urdf(urdf)
    try:
        if base == "fixed":
            model = pin.buildModelFromUrdf(str(urdf))
        else:
            root = pin.JointModelFreeFlyer() if base == "free-flyer" else pin.JointModelPlanar()
            model = pin.buildModelFromUrdf(str(urdf), root, "base")
    except Exception as exc:
        raise ModelError(f"Pinocchio cannot build the model: {exc}", file=urdf) from None
    model_check.check_model(model, urdf)
    return model


def with_joint_values(model: pin.Model, q, values: dict[str, float]):
    """A copy of the configuration ``q`` with the 1-DOF joints of ``values`` (name →
    value [rad or m]) set: revolute and prismatic joints to the value, continuous ones
    to ``(cos, sin)`` of it; other joints are left as they are."""
    q = q.copy()
    for name, value in values.items():
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 1:
            q[jm.idx_q] = value
        elif jm.nq == 2 and jm.nv == 1:
            q[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
    return q


def lock_joints(model: pin.Model, locked: dict[str, float]) -> pin.Model:
    """``model`` with the joints of ``locked`` (name → value [rad or m]) welded at their
    value: Pinocchio's ``buildReducedModel``; their links stay as frames, so outputs
    and meshes on them still work."""
    q_ref = with_joint_values(model, pin.neutral(model), locked)
    ids = [model.getJointId(name) for name in locked]
    # Pinocchio's reduction looks the locked joints' frames up by name, which fails when
    # a link has the joint's name (so100's "gripper"): rename such links for the
    # reduction, then back
    hidden = {}
    for i, f in enumerate(model.frames):
        if f.name in locked and f.type == pin.FrameType.BODY:
            hidden[f"{f.name}\x00link"] = f.name
            f.name = f"{f.name}\x00link"
            model.frames[i] = f
    reduced = pin.buildReducedModel(model, sorted(ids), q_ref)
    for m in (model, reduced):
        for i, f in enumerate(m.frames):
            if f.name in hidden:
                f.name = hidden[f.name]
                m.frames[i] = f
    return reduced
