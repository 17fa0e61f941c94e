"""Browser playback of a run with meshcat: a self-contained HTML page or a live server.

The scene is rebuilt from the run folder alone: the URDF named in ``result.meta["urdf"]``
is loaded again with Pinocchio and every node's joint placements come from forward
kinematics of ``result.q`` (minimal coordinates) or from the bodies' planar poses
(absolute coordinates, see :func:`joint_placements`). Shown are

- the robot: its URDF visuals (boxes, cylinders, spheres, capsules and meshes), or,
  for a URDF without visuals, simple link geometry drawn between the joint frames;
- for each output frame the desired path (green line) and the achieved one (red line);
- loop closures (``meta["closures"]``) as two markers that coincide when closed;
- an animation over the whole horizon, pre- and post-actuation included, with meshcat's
  play / pause / time-slider controls.

:func:`write_playback_html` writes the page that ``ffplanner plan`` puts into the run
folder; it needs no network and no server (meshcat's scene is recorded in-process and
exported with ``Visualizer.static_html()``). Opening the page with ``#t=1.25`` in the URL
shows the machine paused at t = 1.25 s after the start of the horizon.
:class:`PlaybackServer` serves the same scene to meshcat's live viewer (``ffplanner view``).

meshcat, tornado and Pinocchio are imported lazily.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import logging
import math
import re
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ffplanner.errors import FFPlannerError, ModelError
from ffplanner.run.result import Result
from ffplanner.viz.markers import ACHIEVED_COLOR, DESIRED_COLOR, draw_markers, marker_transforms
from ffplanner.viz.mesh import buffer_geometry, is_mesh_file, mesh_parts
from ffplanner.viz.outputs import Marker, apply_overlay, output_markers, overlay, scene_points
from ffplanner.viz.urdf import VisualModel, visual_model

if TYPE_CHECKING:  # imported lazily at run time (see above)
    import asyncio

    import tornado.httpserver

_log = logging.getLogger(__name__)

#: meshcat path of everything ffplanner draws
ROOT = "ffplanner"
#: animation key frames per second of horizon time (times are exact, frames may be fractional)
FPS = 100.0
CLOSURE_COLOR = 0xFF00FF
DEFAULT_PORT = 7000


def _zmqserver():
    """meshcat's server module (scene tree, HTML export, static files), imported quietly:
    it imports the deprecated ``zmq.eventloop.ioloop``."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # noqa: F401  (its package import loads the server module too)
        import meshcat.servers.zmqserver as zmqserver
    return zmqserver


# ----------------------------------------------------------------------------- progress
def progress(iterable: Iterable[Any], **kw: Any) -> Iterator[Any]:
    """Wrap a long loop (sweeps, benchmarks) in a tqdm progress bar.

    Keyword arguments go to :class:`tqdm.tqdm` (``total``, ``desc``, ...). By default the
    bar is drawn on stderr only when it is a terminal (``disable=None``), so logs and
    captured output stay clean.
    """
    from tqdm.auto import tqdm

    kw.setdefault("disable", None)
    kw.setdefault("dynamic_ncols", True)
    return iter(tqdm(iterable, **kw))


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
    dirs = [str(p) for p in result.meta.get("package_dirs") or []]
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
        ModelError: ``meta["urdf"]`` is absent or the URDF cannot be loaded.
    """
    import pinocchio as pin

    name = result.meta.get("urdf")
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

    roots = [Path(str(result.meta.get("urdf") or ".")).resolve().parent]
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

    Taken from ``meta["body_coordinates"]`` or from coordinate names ``<link>.x``,
    ``<link>.y``, ``<link>.theta`` (also ``_`` or ``:`` as separator).
    """
    if result.meta.get("body_coordinates"):
        return {str(k): [int(i) for i in v] for k, v in result.meta["body_coordinates"].items()}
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
    coordinates (``meta["formulation"] == "absolute"``): each body's planar pose
    ``(x, y, theta)`` in ``meta["plane"]`` (default ``xy``) places the joint whose child
    link it is.

    Raises:
        FFPlannerError: the coordinates match neither layout.
    """
    import pinocchio as pin

    N = len(result.t)
    out = np.tile(np.eye(4), (N, model.njoints, 1, 1))
    absolute = result.meta.get("formulation") == "absolute"
    bodies = _body_coordinates(result, model) if absolute or result.q.shape[1] != model.nq else None
    if bodies:
        plane = result.meta.get("plane") or "xy"
        at_com = result.meta.get("body_origin") == "com"  # (x, y) of the centre of mass
        for link, (ix, iy, ith) in bodies.items():
            f = model.frames[model.getFrameId(link)]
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
            f"{result.meta.get('urdf')} has nq = {model.nq}, and no body poses were found "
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
    f = model.frames[model.getFrameId(frame)]
    p = np.append(f.placement.translation, 1.0)
    return (placements[:, f.parentJoint] @ p)[:, :3]


def output_paths(result: Result, model, placements: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per output: ``(desired, achieved)`` 3-D points, each (N, 3) [m], at the output's
    true place (:func:`ffplanner.viz.outputs.output_markers`: ``relative_to`` and offset
    outputs in their own frame; an orientation output at its frame's origin).

    Output frames come from ``meta["output_frames"]``; if absent, an output whose name is
    a frame of the model is taken as that frame.
    """
    return {
        k: (m.desired, m.achieved)
        for k, m in output_markers(result, model, placements, overlay(result)).items()
    }


# -------------------------------------------------------------------------------- scene
def _color(rgba) -> tuple[int, float]:
    r, g, b, a = (float(c) for c in rgba)
    to = lambda c: int(round(min(max(c, 0.0), 1.0) * 255))
    return (to(r) << 16) | (to(g) << 8) | to(b), a


def _rot_x90() -> np.ndarray:
    T = np.eye(4)
    T[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return T


def _geometry(obj):
    """meshcat geometry and a local correction transform for one Pinocchio GeometryObject."""
    import meshcat.geometry as mg

    g = obj.geometry
    kind = type(g).__name__
    scale = np.diag(np.append(np.asarray(obj.meshScale, dtype=float), 1.0))
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(g.halfSide))), np.eye(4)
    if kind == "Sphere":
        return mg.Sphere(float(g.radius)), np.eye(4)
    if kind in ("Cylinder", "Capsule"):  # coal: along z; meshcat/three.js: along y
        length = 2.0 * float(g.halfLength) + (2.0 * float(g.radius) if kind == "Capsule" else 0.0)
        return mg.Cylinder(length, float(g.radius)), _rot_x90()
    path = str(getattr(obj, "meshPath", "") or "")
    ext = Path(path).suffix.lower()
    loaders = {".obj": mg.ObjMeshGeometry, ".stl": mg.StlMeshGeometry, ".dae": mg.DaeMeshGeometry}
    if ext in loaders and Path(path).is_file():
        return loaders[ext].from_file(path), scale
    _log.warning("geometry '%s' (%s %s) not drawable, skipped", obj.name, kind, path)
    return None, None


def _link_segments(model) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Simple link geometry: segments ``(joint, start, end)`` in the joint's frame [m]."""
    segs: dict[tuple, tuple[int, np.ndarray, np.ndarray]] = {}
    for j in range(1, model.njoints):
        p = model.parents[j]
        end = model.jointPlacements[j].translation.copy()
        if np.linalg.norm(end) > 1e-6:
            segs[(p, *np.round(end, 9))] = (p, np.zeros(3), end)
    for f in model.frames:
        end = f.placement.translation.copy()
        if f.parentJoint > 0 and np.linalg.norm(end) > 1e-6:
            segs.setdefault((f.parentJoint, *np.round(end, 9)), (f.parentJoint, np.zeros(3), end))
    return list(segs.values())


def _segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transform placing a y-axis meshcat cylinder centred between points a and b."""
    d = b - a
    L = np.linalg.norm(d)
    y = d / L
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = 0.5 * (a + b)
    return T


def _closures(result: Result) -> list[tuple[str, str]]:
    """Frame pairs of the loop closures: ``meta["closures"]``, else the ``closures`` of the
    run's system file (``meta["system_file"]``)."""
    items = result.meta.get("closures")
    if items is None and result.meta.get("system_file"):
        from ffplanner.config import load_yaml  # bounded: no aliases, size-capped

        try:
            items = load_yaml(result.meta["system_file"]).get("closures")
        except FFPlannerError as exc:
            _log.warning("%s: closures not read (%s)", result.meta["system_file"], exc)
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


def safe_name(name: object) -> str:
    """``name`` as a meshcat path segment that is inert in the page: the viewer's control
    panel puts node names into ``innerHTML``, and a URDF's link and joint names are
    untrusted; anything but letters, digits and ``_.:+-`` becomes ``_`` (100 characters
    at most)."""
    return re.sub(r"[^A-Za-z0-9_.:+-]", "_", str(name))[:100] or "_"


def safe_names(names: Iterable[object]) -> list[str]:
    """:func:`safe_name` of each, made unique (two names that differ only in replaced
    characters get the index appended)."""
    out: list[str] = []
    for i, n in enumerate(names):
        s = safe_name(n)
        out.append(s if s not in out else f"{s}_{i}")
    return out


@dataclass
class Scene:
    """What is drawn: placements per node and the lines, all in the world frame [m]."""

    t: np.ndarray  # (N,) [s]
    joint_names: list[str]  # Pinocchio joint names (index 0: universe)
    placements: np.ndarray  # (N, njoints, 4, 4)
    paths: dict[str, tuple[np.ndarray, np.ndarray]]
    closures: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    plane: str | None = None
    markers: dict[str, Marker] = field(default_factory=dict)
    #: points the camera must see (frame origins over the motion, markers), (M, 3) [m]
    points: np.ndarray | None = None

    def _points(self) -> np.ndarray:
        pts = [self.placements[:, :, :3, 3].reshape(-1, 3)]
        pts += [p for pair in self.paths.values() for p in pair]
        if self.points is not None:
            pts.append(self.points)
        return np.vstack(pts)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = self._points()
        return pts.min(axis=0), pts.max(axis=0)


def build_scene(vis, result: Result, mesh_dirs: Iterable[str | Path] = ()) -> Scene:
    """Draw ``result`` into the meshcat visualizer ``vis`` and set its animation.

    Mesh files are drawn (and so embedded in the page) only from :func:`mesh_roots`
    (``mesh_dirs`` adds folders); others are skipped with a warning naming them.
    Returns the :class:`Scene` (placements and paths) that was drawn.
    """
    _zmqserver()
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    model, visual = robot_models(result)
    placements = joint_placements(result, model)
    names = safe_names(model.names)
    markers = {safe_name(k): m for k, m in output_markers(result, model, placements, overlay(result)).items()}
    paths = {k: (m.desired, m.achieved) for k, m in markers.items() if m.kind == "position"}
    plane = result.meta.get("plane")
    if plane is None:
        z = placements[:, :, 2, 3]
        plane = "xy" if np.ptp(z) < 1e-9 else None
    points = scene_points(model, placements, markers)
    lo, hi = points.min(axis=0), points.max(axis=0)
    size = max(float(np.linalg.norm(hi - lo)), 0.1)

    root = vis[ROOT]
    root.delete()
    robot = root["robot"]
    objs = allowed_geometry(visual.geometryObjects, mesh_roots(result, mesh_dirs))
    for i, obj in enumerate(objs):
        mesh = str(getattr(obj, "meshPath", "") or "")
        # small files go as they are (meshcat's own loader, exact); larger ones compacted
        parts = (
            mesh_parts(mesh, tuple(float(a) for a in obj.meshScale))
            if is_mesh_file(mesh) and Path(mesh).is_file() and Path(mesh).stat().st_size > SMALL_MESH_BYTES
            else ()
        )
        if parts:  # compact binary buffers, one per colour, instead of the file's text
            node = robot[names[obj.parentJoint]][f"{i:03d}_{safe_name(obj.name)}"]
            for c, part in enumerate(parts):
                sub = node[f"part{c}"]
                sub.set_object(
                    buffer_geometry(part),
                    mg.MeshPhongMaterial(
                        color=part.color, opacity=part.opacity, transparent=part.opacity < 1.0
                    ),
                )
            node.set_transform(obj.placement.homogeneous)
            continue
        geom, corr = _geometry(obj)
        if geom is None:
            continue
        color, alpha = _color(obj.meshColor)
        material = mg.MeshPhongMaterial(color=color, opacity=alpha, transparent=alpha < 1.0)
        if type(geom).__name__ == "DaeMeshGeometry":
            material = None  # collada files carry their own materials
        node = robot[names[obj.parentJoint]][f"{i:03d}_{safe_name(obj.name)}"]
        node.set_object(geom, material) if material is not None else node.set_object(geom)
        node.set_transform(obj.placement.homogeneous @ corr)
    if not objs:  # no URDF visuals: links between the joint frames, spheres at the joints
        radius = 0.012 * size
        link_mat = mg.MeshPhongMaterial(color=0x3366CC)
        joint_mat = mg.MeshPhongMaterial(color=0xE08020)
        for s, (j, a, b) in enumerate(_link_segments(model)):
            L = float(np.linalg.norm(b - a))
            node = robot[names[j]][f"link_{s:03d}"]
            node.set_object(mg.Cylinder(L, radius), link_mat)
            node.set_transform(_segment_transform(a, b))
        for j in range(1, model.njoints):
            robot[names[j]]["joint"].set_object(mg.Sphere(1.8 * radius), joint_mat)

    lift = np.array([0.0, 0.0, 2e-3 * size])  # desired line drawn just above the achieved one
    for name, (desired, achieved) in paths.items():
        root["paths"][name]["desired"].set_object(
            mg.Line(
                mg.PointsGeometry((desired + lift).T.astype(np.float32)),
                mg.LineBasicMaterial(color=DESIRED_COLOR, linewidth=2),
            )
        )
        root["paths"][name]["achieved"].set_object(
            mg.Line(
                mg.PointsGeometry(achieved.T.astype(np.float32)),
                mg.LineBasicMaterial(color=ACHIEVED_COLOR, linewidth=2),
            )
        )
        red = np.tile(np.array([[0.84], [0.15], [0.16]], dtype=np.float32), (1, len(achieved)))
        root["paths"][name]["achieved_nodes"].set_object(
            mg.Points(  # one dot per time node
                mg.PointsGeometry(achieved.T.astype(np.float32), color=red),
                mg.PointsMaterial(size=0.008 * size, color=ACHIEVED_COLOR),
            )
        )

    draw_markers(root, markers, size)

    closures = {}
    for c, (fa, fb) in enumerate(_closures(result)):
        if not (model.existFrame(fa) and model.existFrame(fb)):
            _log.warning("closure %s-%s: frame not in the model, not drawn", fa, fb)
            continue
        key = f"{c}_{safe_name(fa)}_{safe_name(fb)}"
        closures[key] = (frame_positions(model, placements, fa), frame_positions(model, placements, fb))
        node = root["closures"][key]
        node["a"].set_object(mg.Sphere(0.015 * size), mg.MeshPhongMaterial(color=CLOSURE_COLOR))
        node["b"].set_object(
            mg.Sphere(0.025 * size), mg.MeshPhongMaterial(color=CLOSURE_COLOR, wireframe=True)
        )

    # animation over the whole horizon, t measured from its start
    anim = Animation(default_framerate=FPS)
    t0 = float(result.t[0])
    moving = [j for j in range(model.njoints) if np.ptp(placements[:, j], axis=0).max() > 0.0] or [0]
    for k in range(len(result.t)):
        with anim.at_frame(vis, (float(result.t[k]) - t0) * FPS) as frame:
            for j in moving:
                frame[f"{ROOT}/robot/{names[j]}"].set_transform(placements[k, j])
            for key, (pa, pb) in closures.items():
                for sub, p in (("a", pa[k]), ("b", pb[k])):
                    T = np.eye(4)
                    T[:3, 3] = p
                    frame[f"{ROOT}/closures/{key}/{sub}"].set_transform(T)
            for key, T in marker_transforms(markers, k):
                frame[f"{ROOT}/markers/{key}"].set_transform(T)
    for j in range(model.njoints):
        robot[names[j]].set_transform(placements[0, j])
    for key, T in marker_transforms(markers, 0):
        root["markers"][key].set_transform(T)
    scene = Scene(
        t=result.t,
        joint_names=names,
        placements=placements,
        paths=paths,
        closures=closures,
        plane=plane,
        markers=markers,
        points=points,
    )
    _set_background(vis, scene)
    vis.set_animation(anim, play=True, repetitions=1)
    return scene


#: vertical field of view of meshcat's camera [deg]
CAMERA_FOV = 75.0


def camera_view(scene: Scene) -> dict[str, list[float]]:
    """Camera ``target`` and ``position`` (world frame, z up) [m] framing the scene:
    every frame of the robot over its motion and every output marker inside the view
    (the bounding sphere of :attr:`Scene.points` at 1.15 × the distance that fits it in
    meshcat's 75° field of view); from above for machines in the xy plane, oblique
    otherwise."""
    pts = scene._points()
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(float(np.linalg.norm(pts - centre, axis=1).max()), 0.05)
    d = 1.15 * radius / math.sin(math.radians(CAMERA_FOV) / 2)
    direction = np.array([0.0, -0.05, 1.0]) if scene.plane == "xy" else np.array([0.8, -0.8, 0.6])
    offset = d * direction / np.linalg.norm(direction)
    return {"target": centre.tolist(), "position": (centre + offset).tolist()}


def _set_background(vis, scene: Scene) -> None:
    """Light, neutral background; no grid for planar xy machines (it lies in their plane)."""
    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.86, 0.88, 0.9])
    vis["/Axes"].set_property("visible", False)
    if scene.plane == "xy":
        vis["/Grid"].set_property("visible", False)


# ------------------------------------------------------------------- offline recording
class _Capture:
    """Stands in for the zmq socket of meshcat's server bridge: keeps the last reply."""

    def __init__(self) -> None:
        self.reply = b""

    def send(self, data: bytes) -> None:
        self.reply = data


class OfflineWindow:
    """A meshcat ``ViewerWindow`` that records the scene in-process: no server, no port.

    The commands go through meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``)
    into its scene tree, so ``Visualizer.static_html()`` returns exactly what a running
    meshcat server would export.
    """

    def __init__(self) -> None:
        self.tree = _zmqserver().SceneTree()
        self.websocket_pool: set = set()
        self.zmq_socket = _Capture()
        self.web_url = None

    def forward_to_websockets(self, frames) -> None:  # no viewers attached
        pass

    def _handle(self, frames: list[bytes]) -> bytes:
        _zmqserver().ZMQWebSocketBridge.handle_zmq(self, frames)
        return self.zmq_socket.reply

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        reply = self._handle([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])
        if reply != b"ok":
            raise FFPlannerError(f"meshcat rejected a {data['type']} command: {reply!r}")

    def get_scene(self) -> str:
        return self._handle([b"get_scene"]).decode("utf-8")

    def messages(self) -> list[bytes]:
        """The scene as meshcat websocket messages, in the order a server sends them."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def close(self) -> None:
        pass


def offline_visualizer():
    """A ``meshcat.Visualizer`` recording into an :class:`OfflineWindow`."""
    _zmqserver()
    import meshcat

    return meshcat.Visualizer(window=OfflineWindow())


#: legend added to the viewer page (``title`` is HTML-escaped text)
_PAGE_LEGEND = """
<div id="ffplanner-legend" style="position:fixed;left:8px;bottom:8px;font:12px sans-serif;
 background:rgba(255,255,255,0.8);padding:4px 6px;border-radius:3px">%(title)s<br>
 <span style="color:#1a9e3a">&#9644;</span> desired path &nbsp;
 <span style="color:#d62728">&#9644; &bull;</span> achieved output (dots: time nodes)<br>
 now: <span style="color:#d62728">&#9679;</span> achieved, <span style="color:#1a9e3a">&#9711;</span>
 desired position; orientations as triads (pale: desired)
 &nbsp; <code>#t=1.2</code> in the URL: pause at t = 1.2 s</div>
"""

#: script added to the viewer page: camera framing, ``#t=SECONDS`` seeking (``view`` is
#: JSON with ``<``, ``>``, ``&`` escaped, so no text can close the script element)
_PAGE_SCRIPT = """
(function () {
  var view = %(view)s;   /* meshcat world frame, z up */
  function three(p) { return [p[0], p[2], -p[1]]; }   /* three.js world frame, y up */
  function wanted() {
    var m = /(?:^|[#&?])t=([-+0-9.eE]+)/.exec(location.hash.slice(1) + "&" + location.search.slice(1));
    return m ? parseFloat(m[1]) : null;
  }
  function seek() {
    var t = wanted(), a = viewer.animator;
    if (t === null || !a.actions.length) return;
    a.pause();
    a.seek(t);
    a.display_progress(t);
    document.title = "ffplanner playback t=" + t;
    window.ffplannerSeek = t;
  }
  function setup(tries) {
    if (!viewer.animator.actions.length) {   /* scene commands still being decoded */
      if (tries < 3000) setTimeout(function () { setup(tries + 1); }, 10);
      return;
    }
    var tg = three(view.target), ps = three(view.position);
    viewer.camera.position.set(ps[0], ps[1], ps[2]);
    viewer.controls.target.set(tg[0], tg[1], tg[2]);
    viewer.controls.update();
    seek();
    viewer.set_dirty();
    window.ffplannerReady = true;
  }
  window.addEventListener("hashchange", seek);
  setup(0);
})();
"""


def _title(result: Result) -> str:
    """The legend's first line as HTML: the problem name (untrusted: from the task file or
    a result file) escaped, at most 120 characters of it."""
    name = html.escape(str(result.meta.get("problem", ""))[:120], quote=True)
    return (
        f"ffplanner &middot; {name} &middot; J = "
        f"{result.objective:.6g} &middot; T = {float(result.t[-1] - result.t[0]):.3g} s"
    )


def script_json(obj: Any) -> str:
    """JSON that is safe inside a ``<script>`` element (``<``, ``>``, ``&`` as escapes)."""
    return json.dumps(obj).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _script_hashes(page: str, *extra: str) -> list[str]:
    """CSP source expressions (``'sha256-...'``) of the page's inline scripts and ``extra``."""
    bodies = re.findall(r"<script(?:\s[^>]*)?>(.*?)</script>", page, flags=re.S)
    return [
        "'sha256-" + base64.b64encode(hashlib.sha256(b.encode("utf-8")).digest()).decode() + "'"
        for b in [*bodies, *extra]
    ]


def content_security_policy(script_sources: list[str], connect: str = "data:") -> str:
    """The page's Content-Security-Policy: scripts only those listed (no inline handlers,
    no other inline script), no network but ``connect``; meshcat's control panel needs
    inline styles and its embedded scene is fetched from ``data:`` URLs."""
    return (
        "default-src 'none'; script-src "
        + " ".join(script_sources)
        + f"; connect-src {connect}; img-src data: blob:; style-src 'unsafe-inline'; "
        "font-src data:; worker-src blob:; base-uri 'none'; form-action 'none'"
    )


def _with_script(
    page: str, result: Result, scene: Scene, script_sources: tuple[str, ...] = (), connect: str = "data:"
) -> tuple[str, str]:
    """The viewer page with ffplanner's legend and script added, and its CSP.

    The hashes cover the viewer page's own scripts (meshcat's library and scene commands,
    whose data are base64) and ffplanner's script, taken before the legend (the only place
    with text from the run) goes in. Returns ``(page, csp)``.
    """
    from ffplanner.run.runfolder import PAGE_TAG

    script = _PAGE_SCRIPT % {"view": script_json(camera_view(scene))}
    csp = content_security_policy([*script_sources, *_script_hashes(page, script)], connect)
    page = page.replace("<title>MeshCat</title>", "<title>ffplanner playback</title>", 1)
    head = f'<meta charset=utf-8>{PAGE_TAG}<meta http-equiv="Content-Security-Policy" content="{csp}">'
    page = page.replace("<meta charset=utf-8>", head, 1)
    extra = _PAGE_LEGEND % {"title": _title(result)} + f"<script>{script}</script>\n"
    i = page.rfind("</body>")
    return page[:i] + extra + page[i:], csp


def playback_html(result: Result, mesh_dirs: Iterable[str | Path] = ()) -> str:
    """The self-contained playback page of ``result`` (HTML text); ``mesh_dirs``: see
    :func:`build_scene`."""
    vis = offline_visualizer()
    scene = build_scene(vis, result, mesh_dirs)
    return _with_script(vis.static_html(), result, scene)[0]


def write_playback_html(path: Path, result: Result, mesh_dirs: Iterable[str | Path] = ()) -> Path:
    """Write the self-contained meshcat playback page of ``result`` to ``path``.

    The page embeds meshcat's viewer and the whole scene (no network needed); it plays
    the motion over the whole horizon; ``path#t=SECONDS`` opens it paused at a time.
    Written atomically (temporary file, then rename).
    """
    path = Path(path)
    html = playback_html(result, mesh_dirs)
    from ffplanner.run.result import atomic_file

    with atomic_file(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- live server
class PlaybackServer:
    """Serve the scene of ``result`` to meshcat's live viewer over HTTP + websocket.

    The page is meshcat's own viewer (``/static/``); on connection the websocket sends
    the recorded scene, as a meshcat server does. Runs its event loop in a thread;
    ``close()`` stops it and releases the port. Binds ``host`` (default 127.0.0.1).

    Args:
        result: the run to show.
        host: address to bind.
        port: TCP port; ``None`` picks the first free one from 7000.

    Raises (from :meth:`start`):
        FFPlannerError: the port is in use (or no free port was found).
    """

    def __init__(
        self,
        result: Result,
        host: str = "127.0.0.1",
        port: int | None = None,
        mesh_dirs: Iterable[str | Path] = (),
    ) -> None:
        self.result = result
        self.host = host
        self.port = port
        self._window = OfflineWindow()
        _zmqserver()
        import meshcat

        scene = build_scene(meshcat.Visualizer(window=self._window), result, mesh_dirs)
        self._messages = self._window.messages()
        zs = _zmqserver()
        index = Path(zs.VIEWER_ROOT, zs.VIEWER_HTML).read_text(encoding="utf-8")
        # served with its CSP as a header too (a header also covers the static files);
        # the page loads meshcat's library from this server
        page, csp = _with_script(index, result, scene, ("'self'",), connect="'self'")
        self._index = page.encode("utf-8")
        self._csp = csp
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: tornado.httpserver.HTTPServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("", "0.0.0.0") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/static/"

    def _make_app(self):
        import tornado.web
        import tornado.websocket

        zs = _zmqserver()

        messages, index, csp = self._messages, self._index, self._csp
        allowed = self.allowed_host

        def guard(handler) -> None:
            """Refuse a request whose Host header names another host (DNS rebinding: a
            web page of another site that resolves its name to this machine)."""
            if not allowed(handler.request.host):
                raise tornado.web.HTTPError(403, reason="unexpected Host header")
            handler.set_header("Content-Security-Policy", csp + "; frame-ancestors 'none'")
            handler.set_header("X-Content-Type-Options", "nosniff")

        class Index(tornado.web.RequestHandler):
            def prepare(self) -> None:
                guard(self)

            def get(self, _name=None) -> None:
                self.set_header("Content-Type", "text/html; charset=utf-8")
                self.set_header("Cache-Control", "no-store")
                self.write(index)

        class Static(zs.StaticFileHandlerNoCache):
            def prepare(self) -> None:
                guard(self)

        class SceneSocket(tornado.websocket.WebSocketHandler):
            def prepare(self) -> None:
                if not allowed(self.request.host):
                    raise tornado.web.HTTPError(403, reason="unexpected Host header")

            def check_origin(self, origin: str) -> bool:
                """Only the viewer page this server serves may connect (another site's
                page in the same browser may not)."""
                import urllib.parse

                u = urllib.parse.urlsplit(origin)
                return u.scheme == "http" and bool(u.netloc) and allowed(u.netloc)

            def open(self) -> None:
                for m in messages:
                    self.write_message(m, binary=True)

            def on_message(self, message) -> None:  # the viewer sends images only on request
                pass

        return tornado.web.Application(
            [
                (r"/static/(index\.html)?", Index),
                (r"/static/(.*)", Static, {"path": zs.VIEWER_ROOT}),
                (r"/", SceneSocket),
            ]
        )

    def allowed_host(self, netloc: str) -> bool:
        """Whether a Host header (or an Origin's ``host:port``) names this server: the port
        it listens on and, as host, the one it was bound to, ``127.0.0.1``, ``localhost``,
        ``[::1]``, or — when bound to all interfaces — any IP address (never a DNS name
        other than ``localhost``)."""
        import ipaddress

        host, sep, port = netloc.rpartition(":")
        if not sep or not port.isdigit() or int(port) != self.port:
            return False
        host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
        host = host.lower()
        bound = self.host.lower().strip("[]")
        if host in ("127.0.0.1", "localhost", "::1", bound):
            return True
        if bound in ("", "0.0.0.0", "::"):
            try:
                ipaddress.ip_address(host)
            except ValueError:
                return False
            return True
        return False

    def start(self) -> PlaybackServer:
        """Bind and serve in a background thread; returns once listening."""
        import asyncio

        import tornado.httpserver

        ready = threading.Event()
        failure: list[BaseException] = []

        def bind(server) -> None:
            if self.port is not None:
                try:
                    server.listen(self.port, address=self.host)
                except OSError as exc:
                    raise FFPlannerError(
                        f"cannot serve on {self.host}:{self.port}: {exc.strerror or exc} (the port is "
                        "in use by another program or another 'ffplanner view'; pick another with "
                        "--port P, or leave --port out to take the first free port from "
                        f"{DEFAULT_PORT})"
                    ) from None
                return
            for port in range(DEFAULT_PORT, DEFAULT_PORT + 100):
                try:
                    server.listen(port, address=self.host)
                except OSError:
                    continue
                self.port = port
                return
            raise FFPlannerError(
                f"no free port on {self.host} in {DEFAULT_PORT}..{DEFAULT_PORT + 99}; pick one with --port P"
            )

        def run() -> None:
            loop = asyncio.new_event_loop()
            asyncio.set_event_loop(loop)
            try:
                server = tornado.httpserver.HTTPServer(self._make_app())
                bind(server)
            except BaseException as exc:
                failure.append(exc)
                loop.close()
                ready.set()
                return
            self._loop, self._server = loop, server
            ready.set()
            try:
                loop.run_forever()
            finally:
                server.stop()
                loop.run_until_complete(server.close_all_connections())
                loop.close()

        self._thread = threading.Thread(target=run, name="ffplanner-view", daemon=True)
        self._thread.start()
        ready.wait()
        if failure:
            self._thread.join()
            raise failure[0]
        _log.info("serving %s", self.url)
        return self

    def close(self) -> None:
        """Stop serving and release the port (idempotent)."""
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
        self._loop = None

    def __enter__(self) -> PlaybackServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
