"""The meshcat scene of a run: the robot's visuals (or link geometry drawn between the
joint frames), the output markers, loop closures, the animation over the whole horizon
and a camera fitted to the robot and its motion."""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ffplanner.run.result import Result
from ffplanner.viz.markers import ACHIEVED_COLOR, DESIRED_COLOR, draw_markers, marker_transforms
from ffplanner.viz.mesh import buffer_geometry, is_mesh_file, mesh_parts
from ffplanner.viz.outputs import Marker, output_markers, overlay, scene_points

if TYPE_CHECKING:  # imported lazily at run time (see above)
    pass

from ffplanner.viz.run_model import (
    SMALL_MESH_BYTES,
    allowed_geometry,
    closure_frames,
    frame_positions,
    joint_placements,
    mesh_roots,
    robot_models,
)

_log = logging.getLogger(__name__)

#: meshcat path of everything ffplanner draws
ROOT = "ffplanner"
#: animation key frames per second of horizon time (times are exact, frames may be fractional)
FPS = 100.0
CLOSURE_COLOR = 0xFF00FF


def meshcat_server():
    """meshcat's server module (scene tree, HTML export, static files), imported quietly:
    it imports the deprecated ``zmq.eventloop.ioloop``."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # noqa: F401  (its package import loads the server module too)
        import meshcat.servers.zmqserver as zmqserver
    return zmqserver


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
    meshcat_server()
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    model, visual = robot_models(result)
    placements = joint_placements(result, model)
    names = safe_names(model.names)
    markers = {safe_name(k): m for k, m in output_markers(result, model, placements, overlay(result)).items()}
    paths = {k: (m.desired, m.achieved) for k, m in markers.items() if m.kind == "position"}
    plane = result.info.plane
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
    for c, (fa, fb) in enumerate(closure_frames(result)):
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
