"""Reading ``system.yaml``: every field checked against the URDF's model, errors that
name the file and the field (docs/any-urdf.md lists the fields)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ffplanner.config import Section
from ffplanner.errors import ModelError, UnknownNameError
from ffplanner.model import flexible_urdf, robots
from ffplanner.model.closures import KINDS, Closure, make_closure
from ffplanner.model.spec import AXES, PLANES, Output, PassiveJoint
from ffplanner.model.urdf_model import BASES, build_model, frame_id, lock_joints


@dataclass
class SystemSpec:
    """What a system file says, resolved: the arguments of
    :class:`ffplanner.model.system.System` plus the locked joints."""

    model: pin.Model
    actuated: list[str]
    passive: list[PassiveJoint]
    outputs: list[Output]
    gravity: np.ndarray
    plane: str | None
    name: str
    source: Path
    urdf: str
    package_dirs: list[str]
    closures: list[Closure]
    locked: dict[str, float] = field(default_factory=dict)


def parse_system(data: dict[str, Any], path: str | Path) -> SystemSpec:
    """The content of a system file, checked: relative paths are resolved against
    ``path``'s folder and errors name ``path``."""
    path = Path(path)
    sec = Section(data, path)
    sec.check_keys(
        [
            "name",
            "urdf",
            "robot",
            "gravity",
            "plane",
            "actuated",
            "passive",
            "outputs",
            "package_dirs",
            "closures",
            "base",
            "locked",
            "flexible",
        ]
    )
    package_dirs = [str((path.parent / p).resolve()) for p in sec.strings("package_dirs", [])]
    if "robot" in sec:  # a robot by name from example-robot-data (ffplanner.model.robots)
        if "urdf" in sec:
            raise sec.error("robot", "give either 'robot' or 'urdf', not both")
        urdf = robots.urdf_path(sec.string("robot"), file=path, field="robot")
        package_dirs += robots.package_dirs()
    else:
        urdf_rel = sec.string("urdf")
        urdf = (path.parent / urdf_rel).resolve()
    try:
        model = build_model(urdf, package_dirs, sec.string("base", "fixed", choices=list(BASES)))
    except ModelError as exc:
        raise ModelError(f"{exc} (named by field 'urdf' of {path})", file=None) from None
    flex: list[Any] = []  # links made flexible (docs/flexible.md): a transformed URDF, elastic joints
    if sec.raw("flexible", None) is not None:
        urdf, flex = flexible_urdf.apply(sec.section("flexible"), Path(urdf), sec.raw("plane", None), model)
        model = build_model(urdf, package_dirs, sec.string("base", "fixed", choices=list(BASES)))
    locked = locked_values(sec, model, path)
    if locked:
        model = lock_joints(model, locked)
    gravity = np.array(sec.vector("gravity", [0.0, 0.0, -9.81], size=3))
    plane = sec.string("plane", None) if sec.raw("plane", None) is not None else None
    if plane is not None and plane not in PLANES:
        raise sec.error("plane", f"got '{plane}'", expected="one of xy, xz, yz")
    joints = [model.names[i] for i in range(1, model.njoints)]
    psec = sec.section("passive", {})
    # default: every joint neither passive nor locked is actuated, in model order
    flex_names = {f.name for f in flex}
    actuated = sec.strings("actuated", [j for j in joints if j not in psec.keys() and j not in flex_names])
    for i, j in enumerate(actuated):
        if j in locked:
            raise sec.error(
                f"actuated[{i}]", f"joint '{j}' is locked", expected="a joint not listed under 'locked'"
            )
        if j not in joints:
            raise UnknownNameError("joint", j, joints, file=path, field=f"actuated[{i}]")
    passive = []
    for jname in psec.keys():
        if jname in locked:
            raise psec.error(
                jname, f"joint '{jname}' is locked", expected="a joint not listed under 'locked'"
            )
        if jname not in joints:
            raise UnknownNameError("joint", jname, joints, file=path, field=f"passive.{jname}")
        jsec = (
            psec.section(jname, {}) if psec.raw(jname) is not None else Section({}, path, psec.field(jname))
        )
        jsec.check_keys(["stiffness", "damping", "rest"])
        passive.append(
            PassiveJoint(
                jname,
                jsec.number("stiffness", 0.0, low=0.0),
                jsec.number("damping", 0.0, low=0.0),
                jsec.number("rest", 0.0),
            )
        )
    passive += [PassiveJoint(f.name, f.stiffness, f.damping) for f in flex if f.name not in psec.keys()]
    frames = [f.name for f in model.frames]
    outputs = []
    osec = sec.section("outputs")
    if not osec.keys():
        raise osec.error(None, "no outputs defined", expected="at least one named output")
    for oname in osec.keys():
        o = osec.section(oname)
        o.check_keys(["frame", "components", "kind", "reference_rpy", "relative_to", "offset"])
        frame = o.string("frame")
        if not model.existFrame(frame):
            raise UnknownNameError("frame", frame, frames, file=path, field=o.field("frame"))
        if "offset" in o:  # a point fixed in the frame: add an operational frame for it
            off = np.array(o.vector("offset", size=3))
            parent_id = frame_id(model, frame)
            parent = model.frames[parent_id]
            placement = parent.placement * pin.SE3(np.eye(3), off)
            frame = f"{oname}@{frame}"
            model.addFrame(
                pin.Frame(
                    frame,
                    parent.parentJoint,
                    parent_id,
                    placement,
                    pin.FrameType.OP_FRAME,
                )
            )
        comps = o.strings("components")
        if not comps or len(set(comps)) != len(comps) or any(c not in AXES for c in comps):
            raise o.error("components", f"got {comps!r}", expected="distinct axes among x, y, z")
        kind = o.string("kind", "position", choices=["position", "orientation"])
        ref = np.eye(3)
        if "reference_rpy" in o:
            if kind != "orientation":
                raise o.error("reference_rpy", "only orientation outputs have a reference")
            ref = pin.rpy.rpyToMatrix(*o.vector("reference_rpy", size=3))
        rel = o.string("relative_to") if "relative_to" in o else None
        if rel is not None and not model.existFrame(rel):
            raise UnknownNameError("frame", rel, frames, file=path, field=o.field("relative_to"))
        outputs.append(
            Output(
                oname,
                frame,
                frame_id(model, frame),
                tuple(comps),
                kind,
                tuple(float(x) for x in ref.ravel()),
                rel,
                frame_id(model, rel) if rel is not None else -1,
            )
        )
    closures = parse_closures(sec, model, plane, path)
    return SystemSpec(
        model=model,
        actuated=actuated,
        passive=passive,
        outputs=outputs,
        gravity=gravity,
        plane=plane,
        name=sec.string("name", path.parent.name),
        source=path,
        urdf=str(urdf),
        package_dirs=package_dirs,
        closures=closures,
        locked=dict(locked),
    )


def locked_values(sec: Section, model: pin.Model, path: Path) -> dict[str, float]:
    """``locked: {joint: value}`` [rad or m] of a system file, checked against ``model``."""
    if sec.raw("locked", None) is None:
        return {}
    lsec = sec.section("locked")
    joints = [model.names[i] for i in range(1, model.njoints)]
    out: dict[str, float] = {}
    for name in lsec.keys():
        if name not in joints:
            raise UnknownNameError("joint", name, joints, file=path, field=lsec.field(name))
        jm = model.joints[model.getJointId(name)]
        if jm.nv != 1:
            raise lsec.error(
                name,
                f"joint '{name}' has {jm.nv} velocity coordinates",
                expected="a 1-DOF joint (revolute, prismatic or continuous)",
            )
        value = lsec.number(name)
        lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
        if (
            jm.nq == 1
            and np.isfinite(lo)
            and np.isfinite(hi)
            and lo < hi
            and not lo - 1e-9 <= value <= hi + 1e-9
        ):
            raise lsec.error(
                name, f"{value} is outside the joint's URDF limits", expected=f"a value in [{lo:g}, {hi:g}]"
            )
        out[name] = value
    if len(out) == len(joints):
        raise sec.error("locked", "every movable joint is locked", expected="at least one joint left free")
    return out


def parse_closures(sec: Section, model: pin.Model, plane: str | None, path: Path) -> list:
    raw = sec.raw("closures", [])
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise sec.error("closures", f"got {raw!r}", expected="a list of {frames: [a, b], type: ...}")
    frames = [f.name for f in model.frames]
    out = []
    for i, item in enumerate(raw):
        c = Section(item, path, f"closures[{i}]")
        c.check_keys(["name", "frames", "type"])
        pair = c.strings("frames")
        if len(pair) != 2 or pair[0] == pair[1]:
            raise c.error("frames", f"got {pair!r}", expected="two different frame names")
        for j, f in enumerate(pair):
            if not model.existFrame(f):
                raise UnknownNameError("frame", f, frames, file=path, field=f"closures[{i}].frames[{j}]")
        kind = c.string("type", "planar_point" if plane else "point", choices=list(KINDS))
        if kind == "planar_point" and plane is None:
            raise c.error(
                "type",
                "a planar_point closure needs the system's 'plane'",
                expected="plane: xy (or xz, yz) at the top of the system file",
            )
        out.append(make_closure(c.string("name", f"closure{i}"), model, pair[0], pair[1], kind, plane))
    return out
