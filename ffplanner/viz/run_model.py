"""What the playback shows, rebuilt from a run folder alone: the result, the robot's
models (the URDF named in the run), every node's joint placements (minimal or
absolute coordinates) and the outputs' desired and achieved paths."""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ffplanner.errors import FFPlannerError, ModelError
from ffplanner.model.urdf_model import frame_id
from ffplanner.run.result import Result
from ffplanner.viz.outputs import apply_overlay, output_markers, overlay
from ffplanner.viz.urdf import VisualModel, visual_model

if TYPE_CHECKING:  # imported lazily at run time (see above)
    pass

_log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- run folder
def load_run(run_dir: str | Path) -> Result:
    """Load the :class:`Result` of a run folder (``result.npz`` + ``summary.json``).

    Raises:
        FFPlannerError: the folder is missing, is not a folder, or lacks one of the files
            (an incomplete run), naming what is missing.
    """
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise FFPlannerError(
            f"{run_dir}: no such run folder (expected a folder written by 'ffplanner plan TASK --out DIR')"
        )
    if not run_dir.is_dir():
        raise FFPlannerError(
            f"{run_dir}: not a folder (expected a run folder written by 'ffplanner plan TASK --out DIR')"
        )
    missing = [n for n in ("result.npz", "summary.json") if not (run_dir / n).is_file()]
    if missing:
        raise FFPlannerError(
            f"{run_dir}: incomplete run folder, missing {' and '.join(missing)} "
            "(expected result.npz and summary.json as written by 'ffplanner plan')"
        )
    return Result.load(run_dir / "result.npz")


# -------------------------------------------------------------------------------- robot
def _package_dirs(result: Result, urdf: Path) -> list[str]:
    dirs = [str(p) for p in result.info.package_dirs or []]
    dirs += [str(urdf.parent), str(urdf.parent.parent)]
    try:
        dist = metadata.distribution("example-robot-data")
        share = Path(str(dist.locate_file("cmeel.prefix/share")))
        if share.is_dir():
            dirs.append(str(share))
    except metadata.PackageNotFoundError:  # pragma: no cover - a pinned dependency
        pass
    return dirs


def robot_models(result: Result):
    """The Pinocchio model and visual geometry model of the run's URDF.

    Returns:
        ``(model, visual_model)``; ``visual_model`` has no objects if the URDF has no visuals.

    Raises:
        ModelError: ``info.urdf`` is absent or the URDF cannot be loaded.
    """
    import pinocchio as pin

    name = result.info.urdf
    if not name:
        raise ModelError("the run's summary has no 'urdf' entry: cannot draw the robot")
    urdf = Path(name)
    if not urdf.is_file():
        raise ModelError("the URDF named by the run (meta 'urdf') does not exist", file=urdf)
    from ffplanner.model.model_check import check_urdf, parse

    root = parse(urdf)  # size-capped; the result file (and so this name) is untrusted
    if root.tag != "robot":
        raise ModelError(f"not a URDF: the root element is <{root.tag}>", file=urdf)
    check_urdf(urdf, root)
    ov = overlay(result)
    try:
        if ov.base == "fixed":
            model = pin.buildModelFromUrdf(str(urdf))
        else:  # the root joint the system file added (named 'base', as ffplanner.model.system)
            joint = pin.JointModelFreeFlyer() if ov.base == "free-flyer" else pin.JointModelPlanar()
            model = pin.buildModelFromUrdf(str(urdf), joint, "base")
    except Exception as exc:
        raise ModelError(f"Pinocchio cannot build the model: {exc}", file=urdf) from None
    # locked joints welded at their value, offset output frames added: the run's model
    model = apply_overlay(model, ov)
    try:  # the <visual> elements only: no mesh is loaded here (ffplanner.viz.urdf)
        visual = visual_model(model, urdf, _package_dirs(result, urdf))
    except Exception as exc:  # malformed visuals and the like: draw link geometry instead
        _log.warning("%s: URDF visuals not loaded (%s); drawing simple link geometry", urdf, exc)
        visual = VisualModel([])
    return model, visual


#: largest mesh file embedded in a page [bytes]
MAX_MESH_BYTES = 64 << 20
#: mesh files up to this size are embedded as they are; larger ones as compact buffers
#: (ffplanner.viz.mesh) [bytes]
SMALL_MESH_BYTES = 32 << 10


def mesh_roots(result: Result, extra: Iterable[str | Path] = ()) -> list[Path]:
    """Folders whose mesh files may be embedded: the URDF's folder, example-robot-data's
    share folder and ``extra`` (``--allow-mesh-dir``), all with links resolved.

    Not the system file's ``package_dirs`` nor anything a result file names besides its
    URDF: a shared page must not carry files from elsewhere on this machine.
    """
    from ffplanner.model import robots

    roots = [Path(str(result.info.urdf or ".")).resolve().parent]
    try:
        roots += [Path(d).resolve() for d in robots.package_dirs()]
    except Exception:  # no example-robot-data installed
        pass
    roots += [Path(d).resolve() for d in extra]
    return roots


def allowed_geometry(objects: Iterable[Any], roots: list[Path]) -> list[Any]:
    """The geometry objects to draw: primitives, and meshes whose real path lies under one
    of ``roots`` and that are at most :data:`MAX_MESH_BYTES`; the others are skipped with
    a warning naming the file."""
    out = []
    for obj in objects:
        mesh = str(getattr(obj, "meshPath", "") or "")
        if not mesh or type(obj.geometry).__name__ in ("Box", "Sphere", "Cylinder", "Capsule"):
            out.append(obj)
            continue
        real = Path(mesh).resolve()
        if not any(real.is_relative_to(r) for r in roots):
            _log.warning(
                "mesh %s of '%s' is outside the robot's folder and the package paths: "
                "not embedded (to embed it, view the run with --allow-mesh-dir %s)",
                real,
                obj.name,
                real.parent,
            )
            continue
        try:
            size = real.stat().st_size
        except OSError:
            size = 0
        if size > MAX_MESH_BYTES:
            _log.warning(
                "mesh %s of '%s' has %d bytes, more than %d: not embedded",
                real,
                obj.name,
                size,
                MAX_MESH_BYTES,
            )
            continue
        out.append(obj)
    return out


def _se3(x: float, y: float, theta: float, plane: str) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    i, j = {"xy": (0, 1), "xz": (2, 0), "yz": (1, 2)}[plane]
    # rotation about the plane normal by theta, translation in the plane
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    a, b = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}[plane]
    T[a, 3], T[b, 3] = x, y
    return T


def _body_coordinates(result: Result, model) -> dict[str, list[int]] | None:
    """``{link: [ix, iy, itheta]}`` for absolute-coordinate results, else ``None``.

    Taken from ``info.body_coordinates`` or from coordinate names ``<link>.x``,
    ``<link>.y``, ``<link>.theta`` (also ``_`` or ``:`` as separator).
    """
    if result.info.body_coordinates:
        return {str(k): [int(i) for i in v] for k, v in result.info.body_coordinates.items()}
    names = list(result.coordinate_names)
    found: dict[str, dict[str, int]] = {}
    for i, n in enumerate(names):
        m = re.fullmatch(r"(.+)[._:](x|y|z|theta|th|angle)", n)
        if m and model.existFrame(m.group(1)):
            found.setdefault(m.group(1), {})[m.group(2)] = i
    out = {}
    for link, d in found.items():
        ang = next((d[k] for k in ("theta", "th", "angle") if k in d), None)
        lin = [d[k] for k in ("x", "y", "z") if k in d][:2]
        if ang is not None and len(lin) == 2:
            out[link] = [lin[0], lin[1], ang]
    return out or None


def joint_placements(result: Result, model) -> np.ndarray:
    """World placements ``oMi`` of every Pinocchio joint at every node, shape (N, njoints, 4, 4).

    Minimal coordinates (``q`` has ``model.nq`` columns): forward kinematics. Absolute
    coordinates (``info.formulation == "absolute"``): each body's planar pose
    ``(x, y, theta)`` in ``info.plane`` (default ``xy``) places the joint whose child
    link it is.

    Raises:
        FFPlannerError: the coordinates match neither layout.
    """
    import pinocchio as pin

    N = len(result.t)
    out = np.tile(np.eye(4), (N, model.njoints, 1, 1))
    absolute = result.info.formulation == "absolute"
    bodies = _body_coordinates(result, model) if absolute or result.q.shape[1] != model.nq else None
    if bodies:
        plane = result.info.plane or "xy"
        at_com = result.info.body_origin == "com"  # (x, y) of the centre of mass
        for link, (ix, iy, ith) in bodies.items():
            f = model.frames[frame_id(model, link)]
            fMi = np.linalg.inv(f.placement.homogeneous)
            lever = np.asarray(model.inertias[f.parentJoint].lever, dtype=float)
            for k in range(N):
                M = _se3(result.q[k, ix], result.q[k, iy], result.q[k, ith], plane) @ fMi
                if at_com:
                    M[:3, 3] -= M[:3, :3] @ lever
                out[k, f.parentJoint] = M
        return out
    if result.q.shape[1] != model.nq:
        raise FFPlannerError(
            f"the run's configurations have {result.q.shape[1]} coordinates but the URDF model "
            f"{result.info.urdf} has nq = {model.nq}, and no body poses were found "
            "(expected minimal coordinates, or absolute ones named <link>.x/.y/.theta)"
        )
    data = model.createData()
    for k in range(N):
        pin.forwardKinematics(model, data, result.q[k])
        for j in range(model.njoints):
            out[k, j] = data.oMi[j].homogeneous
    return out


def frame_positions(model, placements: np.ndarray, frame: str) -> np.ndarray:
    """World position of ``frame`` at every node, shape (N, 3) [m]."""
    f = model.frames[frame_id(model, frame)]
    p = np.append(f.placement.translation, 1.0)
    return (placements[:, f.parentJoint] @ p)[:, :3]


def output_paths(result: Result, model, placements: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per output: ``(desired, achieved)`` 3-D points, each (N, 3) [m], at the output's
    true place (:func:`ffplanner.viz.outputs.output_markers`: ``relative_to`` and offset
    outputs in their own frame; an orientation output at its frame's origin).

    Output frames come from ``info.output_frames``; if absent, an output whose name is
    a frame of the model is taken as that frame.
    """
    return {
        k: (m.desired, m.achieved)
        for k, m in output_markers(result, model, placements, overlay(result)).items()
    }


def closure_frames(result: Result) -> list[tuple[str, str]]:
    """Frame pairs of the loop closures: ``info.closures``, else the ``closures`` of the
    run's system file (``info.system_file``)."""
    items = result.info.closures
    if items is None and result.info.system_file:
        from ffplanner.config import load_yaml  # bounded: no aliases, size-capped

        try:
            items = load_yaml(result.info.system_file).get("closures")
        except FFPlannerError as exc:
            _log.warning("%s: closures not read (%s)", result.info.system_file, exc)
    if not isinstance(items, list):
        items = []
    out = []
    for c in items or []:
        if isinstance(c, dict):
            frames = c.get("frames") or [c.get("frame_a"), c.get("frame_b")]
        else:
            frames = list(c) if isinstance(c, (list, tuple)) else []
        if isinstance(frames, list) and len(frames) >= 2 and all(isinstance(f, str) for f in frames[:2]):
            out.append((frames[0], frames[1]))
    return out
