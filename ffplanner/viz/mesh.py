"""Compact meshes for the playback page.

meshcat embeds a mesh file as its text (a COLLADA file of a UR5 link is 1-2 MB of XML)
and once per use. Here each mesh file is read once with trimesh (cached by path and
scale), its parts grouped by colour, duplicate vertices merged, simplified by vertex
clustering to a face budget, and sent as binary buffers: float32 positions, int8
normals, uint16 indices (uint32 beyond 65535 vertices). Sizes measured: see
docs/visualization.md.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_log = logging.getLogger(__name__)

#: faces kept per mesh file: a link of an arm stays recognisable at a few thousand
FACE_BUDGET = 4000


@dataclass(frozen=True)
class MeshPart:
    """One colour of a mesh file: ``vertices`` (n, 3) float32 [m, in the file's frame,
    scaled], ``normals`` (n, 3) int8 (unit normal × 127), ``faces`` (m, 3) uint16/uint32,
    ``color`` 0xRRGGBB and ``opacity``."""

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    color: int
    opacity: float


def _ext(code: int, array: np.ndarray, item: int, normalized: bool = False) -> dict:
    import umsgpack

    names = {
        np.dtype(np.float32): "Float32Array",
        np.dtype(np.int8): "Int8Array",
        np.dtype(np.uint16): "Uint16Array",
        np.dtype(np.uint32): "Uint32Array",
    }
    return {
        "itemSize": item,
        "type": names[array.dtype],
        "normalized": normalized,
        "array": umsgpack.Ext(code, np.ascontiguousarray(array).tobytes()),
    }


_CODES = {
    np.dtype(np.float32): 0x17,
    np.dtype(np.int8): 0x11,
    np.dtype(np.uint16): 0x14,
    np.dtype(np.uint32): 0x16,
}


def buffer_geometry(part: MeshPart):
    """A meshcat geometry sending ``part`` as three.js ``BufferGeometry`` buffers."""
    import meshcat.geometry as mg

    class _Buffers(mg.Geometry):
        def lower(self, object_data):
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {
                    "attributes": {
                        "position": _ext(_CODES[part.vertices.dtype], part.vertices, 3),
                        "normal": _ext(_CODES[part.normals.dtype], part.normals, 3, True),
                    },
                    "index": _ext(_CODES[part.faces.dtype], part.faces.ravel(), 1),
                },
            }

    return _Buffers()


def _cluster(v: np.ndarray, f: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering on a grid of ``cell`` [m]: one vertex per occupied cell (the
    mean), faces remapped, collapsed and repeated faces dropped."""
    keys = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
    dims = keys.max(axis=0) + 1
    scalar = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, inv = np.unique(scalar, return_inverse=True)
    inv = inv.ravel()
    n = int(inv.max()) + 1
    counts = np.bincount(inv, minlength=n).astype(float)
    sums = np.column_stack([np.bincount(inv, weights=v[:, i], minlength=n) for i in range(3)])
    nv = sums / counts[:, None]
    nf = inv[f]
    keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    nf = nf[keep]
    if len(nf):  # the same triangle twice (either orientation): keep the first
        srt = np.sort(nf, axis=1)
        _, first = np.unique((srt[:, 0] * n + srt[:, 1]) * n + srt[:, 2], return_index=True)
        nf = nf[np.sort(first)]
    used, nf = np.unique(nf, return_inverse=True)
    return nv[used], nf.reshape(-1, 3)


def simplify(v: np.ndarray, f: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` with at most about ``budget`` faces (vertex clustering with
    a growing cell); unchanged when already within it."""
    if len(f) <= budget or not len(v):
        return v, f
    area = 0.5 * float(
        np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()
    )
    # a surface meshed on a grid of cell c has about 2 area / c² triangles
    cell = max(np.sqrt(2.0 * area / budget), 1e-9)
    for _ in range(30):
        nv, nf = _cluster(v, f, cell)
        if len(nf) <= budget:
            return nv, nf
        cell *= 1.25
    return nv, nf


def _normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals as int8 (× 127)."""
    n = np.zeros_like(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for i in range(3):
        np.add.at(n, f[:, i], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    return np.round(n * 127).astype(np.int8)


def _color_of(geom) -> tuple[tuple[int, int, int], float]:
    """Main colour (RGB bytes) and opacity of a trimesh geometry's visual."""
    vis = getattr(geom, "visual", None)
    rgba = None
    try:
        mat = getattr(vis, "material", None)
        if mat is not None:
            rgba = np.asarray(getattr(mat, "main_color", None), dtype=float)
        elif vis is not None and getattr(vis, "kind", None) in ("face", "vertex"):
            rgba = np.asarray(vis.main_color, dtype=float)
    except Exception:  # trimesh visuals vary by file format: fall back to grey
        rgba = None
    if rgba is None or rgba.size < 3:
        return (180, 180, 180), 1.0
    a = float(rgba[3]) / 255.0 if rgba.size > 3 else 1.0
    return (int(rgba[0]), int(rgba[1]), int(rgba[2])), a


def _collada_groups(path: str) -> dict[tuple, list[tuple[np.ndarray, np.ndarray]]] | None:
    """A COLLADA file's triangles grouped by diffuse colour, read with pycollada directly
    (trimesh's loader merges vertices first, which dominated the page's build); ``None`` when
    pycollada cannot read it."""
    import collada

    try:
        doc = collada.Collada(
            path, ignore=[collada.common.DaeUnsupportedError, collada.common.DaeBrokenRefError]
        )
        unit = float(getattr(doc.assetInfo, "unitmeter", None) or 1.0)
        groups: dict[tuple, list[tuple[np.ndarray, np.ndarray]]] = {}
        for geom in doc.scene.objects("geometry"):
            for prim in geom.primitives():
                if type(prim).__name__ in ("BoundPolylist", "BoundPolygons"):
                    prim = prim.triangleset()
                if type(prim).__name__ != "BoundTriangleSet" or prim.vertex is None:
                    continue
                eff = prim.material.effect if prim.material is not None else None
                diffuse = getattr(eff, "diffuse", None)
                if isinstance(diffuse, tuple) and len(diffuse) >= 3:
                    rgb = tuple(int(round(255 * min(max(float(c), 0.0), 1.0))) for c in diffuse[:3])
                    alpha = float(diffuse[3]) if len(diffuse) > 3 else 1.0
                    key = (rgb, alpha)
                else:
                    key = ((180, 180, 180), 1.0)
                groups.setdefault(key, []).append(
                    (
                        np.asarray(prim.vertex, dtype=float) * unit,
                        np.asarray(prim.vertex_index, dtype=np.int64).reshape(-1, 3),
                    )
                )
        return groups
    except Exception as exc:  # pycollada raises many types on odd files: try trimesh
        _log.debug("pycollada could not read %s (%s)", path, exc)
        return None


def _trimesh_groups(path: str) -> dict[tuple, list[tuple[np.ndarray, np.ndarray]]]:
    """Any mesh file trimesh reads, its parts grouped by colour (empty on failure)."""
    import trimesh

    try:
        scene = trimesh.load(path, force="scene", process=False)
    except Exception as exc:  # any reader error: nothing drawn for this file
        _log.warning("mesh %s not read (%s)", path, exc)
        return {}
    if not isinstance(scene, trimesh.Scene):  # force="scene" returns one; typed as any Geometry
        return {}
    groups: dict[tuple, list[tuple[np.ndarray, np.ndarray]]] = {}
    for node in scene.graph.nodes_geometry:
        T, name = scene.graph[node]
        geom = scene.geometry[name]
        if not hasattr(geom, "faces") or not len(geom.faces):
            continue
        v = np.asarray(geom.vertices, dtype=float) @ T[:3, :3].T + T[:3, 3]
        groups.setdefault(_color_of(geom), []).append((v, np.asarray(geom.faces, dtype=np.int64)))
    return groups


@functools.lru_cache(maxsize=256)
def mesh_parts(
    path: str, scale: tuple[float, float, float], budget: int = FACE_BUDGET
) -> tuple[MeshPart, ...]:
    """The compact parts of the mesh file ``path`` scaled by ``scale``; cached, so a file
    used by several links (the Panda's two fingers) is read and simplified once.

    Returns an empty tuple (with a warning) for a file that cannot be read.
    """
    groups = _collada_groups(path) if path.lower().endswith(".dae") else None
    if groups is None:
        groups = _trimesh_groups(path)
    total = sum(len(f) for parts in groups.values() for _, f in parts) or 1
    out = []
    s = np.asarray(scale, dtype=float)
    for (rgb, alpha), items in groups.items():
        offs = np.cumsum([0] + [len(v) for v, _ in items])
        v = np.vstack([v for v, _ in items]) * s
        f = np.vstack([f + o for (_, f), o in zip(items, offs[:-1], strict=True)])
        # merge coincident vertices (files store one per face corner)
        v, f = _cluster(v, f, 1e-6 * max(float(np.ptp(v, axis=0).max()), 1e-9))
        share = max(int(budget * len(f) / total), 200)
        v, f = simplify(v, f, share)
        if not len(f):
            continue
        idx = np.uint16 if len(v) < 65536 else np.uint32
        color = (rgb[0] << 16) | (rgb[1] << 8) | rgb[2]
        out.append(MeshPart(v.astype(np.float32), _normals(v, f), f.astype(idx), color, alpha))
    return tuple(out)


def is_mesh_file(path: str) -> bool:
    """A mesh format trimesh reads here (COLLADA, STL, OBJ, PLY)."""
    return Path(path).suffix.lower() in (".dae", ".stl", ".obj", ".ply")
