"""What a robot offers before a system file exists: joints, frames, masses, DOF.

:func:`describe` reads a robot by name (example-robot-data, :mod:`ffplanner.model.robots`), a
URDF file or a ``system.yaml`` (then with its locked, actuated and passive joints and its
outputs) and returns a plain dictionary (what ``ffplanner inspect --json`` prints);
:func:`skeleton` writes a ``system.yaml`` to start from; :func:`text` the human-readable
listing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from ffplanner.errors import ConfigError

if TYPE_CHECKING:
    import pinocchio as pin

    from ffplanner.model.system import System

#: URDF joint types Pinocchio builds, and the name the listing gives them
_KINDS = ("revolute", "continuous", "prismatic", "floating", "planar", "fixed")


def _urdf_joints(urdf: Path) -> dict[str, dict[str, Any]]:
    """URDF joint name → type, axis, limits (lower/upper [rad or m], effort [N m or N],
    velocity [rad/s or m/s]) as the file states them."""
    from ffplanner.model.model_check import parse

    root = parse(urdf)
    out: dict[str, dict[str, Any]] = {}
    for j in root.findall("joint"):
        name = j.get("name")
        if name is None:  # Pinocchio builds no joint without a name: nothing to list
            continue
        axis = j.find("axis")
        lim = j.find("limit")
        parent = j.find("parent")
        child = j.find("child")
        limits = {}
        if lim is not None:
            for key in ("lower", "upper", "effort", "velocity"):
                value = lim.get(key)
                if value is not None:
                    limits[key] = float(value)
        out[name] = {
            "type": j.get("type"),
            "axis": [float(a) for a in (axis.get("xyz", "1 0 0") if axis is not None else "1 0 0").split()],
            "parent": parent.get("link") if parent is not None else None,
            "child": child.get("link") if child is not None else None,
            "limits": limits,
            "mimic": j.find("mimic") is not None,
        }
    return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) and abs(x) < 1e10 else None


def _resolve(source: str | Path | None, robot: str | None) -> tuple[str, Path, System | None, pin.Model]:
    """``(kind, urdf path, System or None, model)`` for a robot name, URDF or system file."""
    from ffplanner.model import robots
    from ffplanner.model.system import System
    from ffplanner.model.urdf_model import build_model

    if robot is not None:
        urdf = robots.urdf_path(robot, field="--robot")
        return "robot", urdf, None, build_model(urdf)
    if source is None:
        raise ConfigError("no robot given", expected="a URDF, a system.yaml, or --robot NAME")
    path = Path(source)
    if not path.is_file():
        raise ConfigError("no such file", file=path, expected="a URDF, a system.yaml, or --robot NAME")
    if path.suffix.lower() in (".yaml", ".yml"):
        system = System.from_file(path)
        if system.urdf is None:  # from_file always records the URDF it built the model from
            raise ConfigError("the system names no URDF", file=path, field="urdf", expected="a URDF or robot")
        return "system", Path(system.urdf), system, system.model
    return "urdf", path, None, build_model(path)


def describe(source: str | Path | None = None, robot: str | None = None) -> dict[str, Any]:
    """The joints, frames, masses and DOF of a robot.

    Args:
        source: a URDF file or a ``system.yaml`` (ignored when ``robot`` is given).
        robot: an example-robot-data name (``ffplanner.model.robots.available()``).

    Returns:
        ``{"source", "kind", "urdf", "nq", "nv", "joints": [...], "frames": [...],
        "links": [...], "total_mass" [kg], "dof", "skeleton"}``; joints carry ``type``,
        ``axis``, ``limits`` (from the model: position [rad or m], effort, velocity),
        ``nq``, ``nv`` and, for a system file, ``role`` (actuated / passive / locked).
    """
    kind, urdf, system, model = _resolve(source, robot)
    info = _urdf_joints(urdf)
    roles: dict[str, str] = {}
    if system is not None:
        roles.update({j: "actuated" for j in system.actuated})
        roles.update({p.name: "passive" for p in system.passive})
        roles.update({j: "locked" for j in system.locked})
    joints = []
    for i in range(1, model.njoints):
        name = model.names[i]
        jm = model.joints[i]
        u = info.get(name, {})
        iq, iv = jm.idx_q, jm.idx_v
        jtype = u.get("type") or jm.shortname()
        entry = {
            "name": name,
            "type": jtype,
            "axis": u.get("axis"),
            "nq": jm.nq,
            "nv": jm.nv,
            "limits": {
                "lower": [_finite(x) for x in model.lowerPositionLimit[iq : iq + jm.nq]]
                if jtype != "continuous"
                else None,
                "upper": [_finite(x) for x in model.upperPositionLimit[iq : iq + jm.nq]]
                if jtype != "continuous"
                else None,
                "effort": [_finite(x) for x in model.effortLimit[iv : iv + jm.nv]],
                "velocity": [_finite(x) for x in model.velocityLimit[iv : iv + jm.nv]],
            },
            "parent_link": u.get("parent"),
            "child_link": u.get("child"),
            "mimic": bool(u.get("mimic", False)),
        }
        if system is not None:
            entry["role"] = roles.get(name, "actuated")
        joints.append(entry)
    for name, value in system.locked.items() if system is not None else ():
        u = info.get(name, {})
        joints.append(
            {
                "name": name,
                "type": u.get("type"),
                "axis": u.get("axis"),
                "nq": 0,
                "nv": 0,
                "role": "locked",
                "value": value,
                "limits": u.get("limits"),
                "parent_link": u.get("parent"),
                "child_link": u.get("child"),
                "mimic": bool(u.get("mimic", False)),
            }
        )
    frames = [
        {"name": f.name, "type": str(f.type).rsplit(".", 1)[-1], "joint": model.names[f.parentJoint]}
        for f in model.frames
    ]
    links = [
        {"name": model.names[i], "body_of_joint": model.names[i], "mass": float(model.inertias[i].mass)}
        for i in range(model.njoints)
    ]
    total = float(sum(inertia.mass for inertia in model.inertias))
    out = {
        "source": str(robot if robot is not None else source),
        "kind": kind,
        "urdf": str(urdf),
        "nq": int(model.nq),
        "nv": int(model.nv),
        "dof": int(model.nv),
        "joints": joints,
        "frames": frames,
        "body_masses": links,
        "total_mass": total,
    }
    if system is not None:
        out["actuated"] = list(system.actuated)
        out["passive"] = [p.name for p in system.passive]
        out["outputs"] = {
            o.name: {"frame": o.frame, "kind": o.kind, "components": list(o.components)}
            for o in system.outputs
        }
        out["counts"] = {
            "actuators": system.nu,
            "output_components": system.ny,
            "closure_rows": system.nlam,
            "coordinates": system.nv,
        }
    out["skeleton"] = skeleton(out, robot=robot)
    return out


def _tool_frame(desc: dict[str, Any], joints: list[dict[str, Any]]) -> str:
    """The frame farthest down the chain: the last frame on the last of ``joints``."""
    last = joints[-1]["name"] if joints else "universe"
    frames = [f["name"] for f in desc["frames"] if f["joint"] == last]
    return frames[-1] if frames else desc["frames"][-1]["name"]


def _rest(joint: dict[str, Any]) -> float:
    """0, or the middle of the joint's range when 0 is outside it [rad or m]."""
    lim = joint.get("limits") or {}
    lo, hi = (lim.get("lower") or [None])[0], (lim.get("upper") or [None])[0]
    if lo is None or hi is None or lo <= 0.0 <= hi:
        return 0.0
    return round(0.5 * (lo + hi), 3)


def skeleton(desc: dict[str, Any], robot: str | None = None) -> str:
    """A ``system.yaml`` to start from: the robot, gravity, one passive elastic joint
    (commented alternatives), and a 3-D position output on the tool frame."""
    movable = [j for j in desc["joints"] if j["nv"] == 1 and j.get("role") != "locked"]
    head: dict[str, str | list[float]] = {"name": Path(desc["urdf"]).stem}
    if robot is not None:
        head["robot"] = robot
    else:
        head["urdf"] = desc["urdf"]
    head["gravity"] = [0.0, 0.0, -9.81]
    lines = [yaml.safe_dump(head, sort_keys=False, default_flow_style=None).rstrip()]
    lines.append("# every joint neither passive nor locked is actuated (or list 'actuated:')")
    # prismatic joints after revolute ones are grippers: locked, so the counts work
    revolute = [i for i, j in enumerate(movable) if j["type"] != "prismatic"]
    grip = [j for j in movable[revolute[-1] + 1 :]] if revolute else []
    if grip:
        lines.append(
            "locked: {"
            + ", ".join(f"{j['name']}: {_rest(j)}" for j in grip)
            + "}   # [m]; delete to keep them"
        )
    arm = [j for j in movable if j not in grip]
    if arm:
        mid = arm[len(arm) // 2]
        lines += [
            "passive:",
            f"  {mid['name']}: {{stiffness: 100.0, damping: 1.0, rest: {_rest(mid)}}}"
            "   # N m/rad, N m s/rad, rad",
        ]
    lines.append("# joints: " + ", ".join(f"{j['name']} ({j['type']})" for j in movable))
    lines += ["outputs:", f"  tool: {{frame: {_tool_frame(desc, arm)}, components: [x, y, z]}}   # [m]"]
    return "\n".join(lines) + "\n"


def text(desc: dict[str, Any]) -> str:
    """The human-readable listing of :func:`describe`'s dictionary."""

    def rng(lim):
        if not lim or not lim.get("lower") or lim["lower"][0] is None:
            return "unbounded"
        return f"[{lim['lower'][0]:.4g}, {lim['upper'][0]:.4g}]"

    out = [
        f"{desc['source']} ({desc['kind']}): {desc['urdf']}",
        f"nq = {desc['nq']}, nv = {desc['nv']} (DOF {desc['dof']}), total mass {desc['total_mass']:.4g} kg",
        "",
        "joints:",
    ]
    for j in desc["joints"]:
        role = f"  [{j['role']}" + (f" at {j['value']:g}]" if "value" in j else "]") if "role" in j else ""
        axis = " ".join(f"{a:g}" for a in j["axis"]) if j.get("axis") else "-"
        lim = j["limits"] or {}
        eff = (lim.get("effort") or [None])[0] if isinstance(lim.get("effort"), list) else None
        out.append(
            f"  {j['name']:<28} {j['type'] or '?':<10} axis ({axis})  nq={j['nq']} "
            f"nv={j['nv']}  position {rng(lim) if 'lower' in lim else 'unbounded'}"
            + (f"  effort {eff:g}" if eff else "")
            + role
        )
    out += ["", "frames (frame <- joint):"]
    out += [f"  {f['name']:<32} {f['type']:<8} <- {f['joint']}" for f in desc["frames"]]
    out += ["", "body masses [kg] (the body moved by each joint):"]
    out += [f"  {b['name']:<32} {b['mass']:.4g}" for b in desc["body_masses"] if b["mass"] > 0]
    if "counts" in desc:
        c = desc["counts"]
        out += [
            "",
            f"counts: {c['actuators']} actuators, {c['output_components']} output "
            f"components, {c['closure_rows']} closure rows, {c['coordinates']} coordinates",
        ]
    out += ["", "system.yaml skeleton:", desc["skeleton"]]
    return "\n".join(out)


def as_json_ready(desc: dict[str, Any]) -> dict[str, Any]:
    """``desc`` with numpy scalars turned into Python numbers (``json.dumps`` safe)."""

    def conv(x):
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [conv(v) for v in x]
        if isinstance(x, np.generic):
            return x.item()
        return x

    return conv(desc)
