"""The playback's moving output markers (see :mod:`ffplanner.viz.outputs` for where they
are): a red ball (achieved) in three green rings (desired) for a position output, two
frame triads (achieved, and the desired one pale and longer) for an orientation output;
all drawn without depth test, since a tool frame usually lies inside its flange.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ffplanner.viz.outputs import Marker

DESIRED_COLOR = 0x1A9E3A  # green
ACHIEVED_COLOR = 0xD62728  # red


def _triad(scale: float, pale: bool):
    """A frame triad (x red, y green, z blue) of axis length ``scale`` [m]; ``pale``: the
    desired orientation's lighter colours."""
    import meshcat.geometry as mg

    rgb = np.array([[1.0, 0.0, 0.0], [0.0, 0.7, 0.0], [0.0, 0.2, 1.0]])
    if pale:
        rgb = 0.45 * rgb + 0.55
    pos = np.zeros((3, 6), dtype=np.float32)
    col = np.zeros((3, 6), dtype=np.float32)
    for a in range(3):
        pos[a, 2 * a + 1] = scale
        col[:, 2 * a] = col[:, 2 * a + 1] = rgb[a]
    return mg.LineSegments(
        mg.PointsGeometry(pos, color=col),
        mg.LineBasicMaterial(
            vertexColors=True, linewidth=4 if pale else 2, depthTest=False, transparent=True, opacity=0.95
        ),
    )


def _rings(radius: float, n: int = 32):
    """Three green great circles of ``radius`` [m] (the desired position: an open cage
    around the achieved ball, visible from any side)."""
    import meshcat.geometry as mg

    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    c, s = radius * np.cos(a), radius * np.sin(a)
    z = np.zeros_like(a)
    pts = []
    for ring in ((c, s, z), (c, z, s), (z, c, s)):
        p = np.column_stack(ring)
        pts.append(np.repeat(p, 2, axis=0)[1:-1])  # segment pairs (p_i, p_i+1)
    pos = np.vstack(pts).T.astype(np.float32)
    return mg.LineSegments(
        mg.PointsGeometry(pos),
        mg.LineBasicMaterial(
            color=DESIRED_COLOR, linewidth=2, depthTest=False, transparent=True, opacity=0.95
        ),
    )


def draw_markers(root, markers: dict[str, Marker], size: float) -> None:
    """The moving markers: at each position output a red ball (achieved) inside a green
    wire ball (desired); at each orientation output two triads (achieved: full colours,
    desired: pale and 1.4 × longer)."""
    import meshcat.geometry as mg

    # drawn over the robot (no depth test): a tool frame usually sits inside its flange
    for key, m in markers.items():
        node = root["markers"][key]
        if m.kind == "position":
            node["achieved"].set_object(
                mg.Sphere(0.012 * size),
                mg.MeshBasicMaterial(color=ACHIEVED_COLOR, depthTest=False, transparent=True, opacity=0.95),
            )
            node["desired"].set_object(_rings(0.025 * size))
        else:
            node["achieved"].set_object(_triad(0.08 * size, pale=False))
            node["desired"].set_object(_triad(0.112 * size, pale=True))


def marker_transforms(markers: dict[str, Marker], k: int) -> Iterator[tuple[str, np.ndarray]]:
    """``(meshcat path below markers/, world transform)`` of every marker at node ``k``."""
    for key, m in markers.items():
        for sub, p, R in (
            ("achieved", m.achieved[k], m.rot_achieved),
            ("desired", m.desired[k], m.rot_desired),
        ):
            T = np.eye(4)
            T[:3, 3] = p
            if R is not None:
                T[:3, :3] = R[k]
            yield f"{key}/{sub}", T
