"""What the playback draws for the outputs, and the model it draws them on.

The run's system file (``info.system_file``, read bounded) says what the result file
does not: the locked joints and the root joint (so the page's model has the run's
coordinates), points offset in a frame (their ``<output>@<frame>`` frames are added
again), and for each output its kind, ``relative_to`` frame and orientation reference.
From these, per output and node:

- a position output: the achieved point (the frame's origin) and the desired one, the
  prescribed components replaced by ``y_des`` *in the output's own frame*
  (``p_r + R_r ỹ_des`` for ``relative_to`` outputs);
- an orientation output: the achieved rotation of the frame and the desired one,
  ``R_r R_ref exp(ẽ_des)`` with the prescribed components of the rotation vector replaced,
  both drawn as frame triads at the frame's origin.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from ffplanner.errors import FFPlannerError
from ffplanner.model.urdf_model import frame_id
from ffplanner.run.result import Result

_log = logging.getLogger(__name__)
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class OutputSpec:
    """One output as the system file declares it (what the drawing needs)."""

    name: str
    frame: str
    kind: str = "position"
    relative_to: str | None = None
    reference_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Overlay:
    """The parts of the run's system file the page's model and markers need."""

    locked: dict[str, float]
    base: str
    outputs: dict[str, OutputSpec]


def _vec3(x: Any) -> tuple[float, float, float] | None:
    """``x`` as three finite floats, ``None`` unless it is a list of three numbers."""
    if (
        isinstance(x, list | tuple)
        and len(x) == 3
        and all(isinstance(a, int | float) and not isinstance(a, bool) and np.isfinite(a) for a in x)
    ):
        return float(x[0]), float(x[1]), float(x[2])
    return None


def overlay(result: Result) -> Overlay:
    """The run's locked joints, base and output declarations (empty when the run names
    no readable system file: then outputs are drawn as world positions of their frames)."""
    data: dict[str, Any] = {}
    name = result.info.system_file
    if name:
        from ffplanner.config import load_yaml  # bounded: no aliases, size-capped

        try:
            loaded = load_yaml(name)
            data = loaded if isinstance(loaded, dict) else {}
        except FFPlannerError as exc:
            _log.warning("%s: system file not read for the playback (%s)", name, exc)
    locked = {}
    for k, v in (data.get("locked") or {}).items() if isinstance(data.get("locked"), dict) else ():
        if isinstance(k, str) and isinstance(v, int | float) and not isinstance(v, bool):
            locked[k] = float(v)
    base = data["base"] if data.get("base") in ("free-flyer", "planar") else "fixed"
    outputs = {}
    raw = data["outputs"] if isinstance(data.get("outputs"), dict) else {}
    for oname, o in raw.items():
        if not isinstance(o, dict) or not isinstance(o.get("frame"), str):
            continue
        rel = o.get("relative_to")
        outputs[str(oname)] = OutputSpec(
            str(oname),
            o["frame"],
            "orientation" if o.get("kind") == "orientation" else "position",
            rel if isinstance(rel, str) else None,
            _vec3(o.get("reference_rpy")) or (0.0, 0.0, 0.0),
            _vec3(o.get("offset")),
        )
    return Overlay(locked, base, outputs)


def apply_overlay(model, ov: Overlay):
    """``model`` with the run's locked joints welded and its offset frames added (a new
    model when joints are locked); unknown names are skipped with a warning."""
    import pinocchio as pin

    locked = {}
    names = list(model.names)
    for j, v in ov.locked.items():
        if j in names and model.joints[model.getJointId(j)].nv == 1:
            locked[j] = v
        else:
            _log.warning("locked joint '%s' not in the model: drawn at its neutral value", j)
    if locked:
        from ffplanner.model.urdf_model import lock_joints

        model = lock_joints(model, locked)
    for o in ov.outputs.values():
        name = f"{o.name}@{o.frame}"
        if o.offset is None or not model.existFrame(o.frame) or model.existFrame(name):
            continue
        parent = model.frames[frame_id(model, o.frame)]
        placement = parent.placement * pin.SE3(np.eye(3), np.array(o.offset))
        model.addFrame(
            pin.Frame(name, parent.parentJoint, frame_id(model, o.frame), placement, pin.FrameType.OP_FRAME)
        )
    return model


def frame_transforms(model, placements: np.ndarray, frame: str) -> np.ndarray:
    """World transform of ``frame`` at every node, shape (N, 4, 4)."""
    f = model.frames[frame_id(model, frame)]
    return placements[:, f.parentJoint] @ f.placement.homogeneous


@dataclass
class Marker:
    """One output's drawing: ``desired`` and ``achieved`` points (N, 3) [m]; for
    orientation outputs also the rotations (N, 3, 3) drawn as triads at ``achieved``."""

    kind: str
    desired: np.ndarray
    achieved: np.ndarray
    rot_desired: np.ndarray | None = None
    rot_achieved: np.ndarray | None = None


def _groups(result: Result) -> dict[str, list[tuple[int, int]]]:
    groups: dict[str, list[tuple[int, int]]] = {}
    for col, label in enumerate(result.output_names):
        name, _, comp = label.rpartition(".")
        if comp in _AXES and name:
            groups.setdefault(name, []).append((col, _AXES[comp]))
    return groups


def output_markers(
    result: Result, model, placements: np.ndarray, ov: Overlay | None = None
) -> dict[str, Marker]:
    """Per output the :class:`Marker` at its true place (see the module docstring)."""
    import pinocchio as pin

    ov = ov or Overlay({}, "fixed", {})
    frames = dict(result.info.output_frames or {})
    out: dict[str, Marker] = {}
    for name, cols in _groups(result).items():
        spec = ov.outputs.get(name)
        frame = frames.get(name, spec.frame if spec else name)
        if not model.existFrame(frame):
            _log.warning("output '%s': frame '%s' not in the model, not drawn", name, frame)
            continue
        Tf = frame_transforms(model, placements, frame)
        rel = spec.relative_to if spec else None
        if rel is not None and not model.existFrame(rel):
            _log.warning("output '%s': frame '%s' not in the model, not drawn", name, rel)
            continue
        Tr = frame_transforms(model, placements, rel) if rel else np.tile(np.eye(4), (len(Tf), 1, 1))
        Rr, pr = Tr[:, :3, :3], Tr[:, :3, 3]
        pf = Tf[:, :3, 3]
        if spec is None or spec.kind == "position":
            local = np.einsum("nji,nj->ni", Rr, pf - pr)  # R_rᵀ (p_f − p_r)
            for col, ax in cols:
                local[:, ax] = result.y_des[:, col]
            out[name] = Marker("position", pr + np.einsum("nij,nj->ni", Rr, local), pf)
            continue
        Rref = pin.rpy.rpyToMatrix(*spec.reference_rpy)
        Rrel = np.einsum("nji,njk->nik", Rr, Tf[:, :3, :3])  # R_rᵀ R_f
        des = np.empty_like(Rrel)
        for k in range(len(Rrel)):
            e = pin.log3(Rref.T @ Rrel[k])
            for col, ax in cols:
                e[ax] = result.y_des[k, col]
            des[k] = Rr[k] @ Rref @ pin.exp3(e)
        out[name] = Marker("orientation", pf, pf, des, Tf[:, :3, :3])
    return out


def scene_points(model, placements: np.ndarray, markers: dict[str, Marker], samples: int = 40) -> np.ndarray:
    """Points the camera must see: every frame's origin at up to ``samples`` nodes spread
    over the horizon, and every marker point (M, 3) [m]."""
    idx = np.unique(np.linspace(0, len(placements) - 1, min(samples, len(placements))).astype(int))
    pts = []
    for f in model.frames:
        T = placements[idx, f.parentJoint] @ f.placement.homogeneous
        pts.append(T[:, :3, 3])
    for m in markers.values():
        pts += [m.desired, m.achieved]
    return np.vstack(pts)
