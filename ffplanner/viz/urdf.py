"""The URDF's visuals for the playback, read without loading any mesh.

``pin.buildGeomFromUrdf`` builds a collision BVH for every mesh, which a drawing never
uses and which cost most of a page's build. Here the ``<visual>`` elements are read
from the URDF (size-capped parse) and attached to the link's frame of the page's model
(so locked joints and a root joint work as in the planner's model); mesh files are read
later, once, by :mod:`ffplanner.viz.mesh`. The objects carry the attributes the scene
code reads from Pinocchio's ``GeometryObject``: ``name``, ``parentJoint``, ``placement``,
``geometry``, ``meshPath``, ``meshScale``, ``meshColor``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Box:
    halfSide: np.ndarray  # noqa: N815 - the name Pinocchio's coal geometry uses


@dataclass(frozen=True)
class Sphere:
    radius: float


@dataclass(frozen=True)
class Cylinder:
    radius: float
    halfLength: float  # noqa: N815 - the name Pinocchio's coal geometry uses


@dataclass(frozen=True)
class Mesh:
    """A mesh file, read by :mod:`ffplanner.viz.mesh` when drawn."""


#: the shapes a ``<visual>`` can hold
Geometry = Box | Sphere | Cylinder | Mesh


@dataclass
class VisualObject:
    """One ``<visual>`` of a link, placed in its parent joint's frame."""

    name: str
    parentJoint: int  # noqa: N815 - Pinocchio's GeometryObject attribute names
    placement: object
    geometry: object
    meshPath: str = ""  # noqa: N815
    meshScale: np.ndarray = field(default_factory=lambda: np.ones(3))  # noqa: N815
    meshColor: np.ndarray = field(default_factory=lambda: np.array([0.9, 0.9, 0.9, 1.0]))  # noqa: N815


@dataclass
class VisualModel:
    """The visuals of a URDF (Pinocchio's ``GeometryModel`` has ``geometryObjects`` too)."""

    geometryObjects: list[VisualObject]  # noqa: N815


def _vec(text: str | None, n: int, default: float) -> np.ndarray:
    try:
        vals = [float(x) for x in (text or "").split()]
    except ValueError:
        vals = []
    return np.array(vals if len(vals) == n else [default] * n, dtype=float)


def _resolve(filename: str, urdf: Path, package_dirs: list[str]) -> str:
    """A mesh file name as a path: ``package://`` against each package directory (and
    the folders above the URDF), ``file://``, or relative to the URDF's folder."""
    if filename.startswith("file://"):
        return filename[len("file://") :]
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg, _, sub = rest.partition("/")
        for d in package_dirs:
            for cand in (Path(d) / rest, Path(d) / sub if Path(d).name == pkg else None):
                if cand is not None and cand.is_file():
                    return str(cand)
        return str(Path(package_dirs[0]) / rest) if package_dirs else rest
    p = Path(filename)
    return str(p if p.is_absolute() else urdf.parent / p)


def visual_model(model, urdf: Path, package_dirs: list[str]) -> VisualModel:
    """The ``<visual>`` elements of ``urdf`` on the links of ``model`` (each on the frame
    named after its link); a link not in the model is skipped with a warning."""
    import pinocchio as pin

    from ffplanner.model.model_check import parse
    from ffplanner.model.urdf_model import frame_id

    root = parse(urdf)
    colors = {}
    for m in root.findall("material"):
        c = m.find("color")
        if m.get("name") and c is not None:
            colors[m.get("name")] = _vec(c.get("rgba"), 4, 0.9)
    out = []
    for link in root.findall("link"):
        name = link.get("name") or ""
        visuals = link.findall("visual")
        if not visuals:
            continue
        if not model.existFrame(name):
            _log.warning("link '%s' not in the model: its visuals are not drawn", name)
            continue
        frame = model.frames[frame_id(model, name)]
        for i, vis in enumerate(visuals):
            org = vis.find("origin")
            xyz = _vec(org.get("xyz") if org is not None else None, 3, 0.0)
            rpy = _vec(org.get("rpy") if org is not None else None, 3, 0.0)
            placement = frame.placement * pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
            geom_el = vis.find("geometry")
            if geom_el is None or not len(geom_el):
                continue
            g = geom_el[0]
            mesh_path, scale = "", np.ones(3)
            filename = g.get("filename")
            geom: Geometry
            if g.tag == "box":
                geom = Box(0.5 * _vec(g.get("size"), 3, 0.0))
            elif g.tag == "sphere":
                geom = Sphere(float(_vec(g.get("radius"), 1, 0.0)[0]))
            elif g.tag == "cylinder":
                geom = Cylinder(
                    float(_vec(g.get("radius"), 1, 0.0)[0]), 0.5 * float(_vec(g.get("length"), 1, 0.0)[0])
                )
            elif g.tag == "mesh" and filename:
                geom = Mesh()
                mesh_path = _resolve(filename, urdf, package_dirs)
                scale = _vec(g.get("scale"), 3, 1.0)
            else:
                continue
            color = np.array([0.9, 0.9, 0.9, 1.0])
            mat = vis.find("material")
            if mat is not None:
                c = mat.find("color")
                color = _vec(c.get("rgba"), 4, 0.9) if c is not None else colors.get(mat.get("name"), color)
            out.append(
                VisualObject(f"{name}_{i}", int(frame.parentJoint), placement, geom, mesh_path, scale, color)
            )
    return VisualModel(out)
