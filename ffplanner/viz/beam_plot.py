"""The deformed beam over time for generated flexible links (:mod:`ffplanner.model.flexible`).

:func:`beam_deflection` returns the beam's points (clamp, element joints, tip) at every
node and their deflection from the straight beam in the clamp's frame; :func:`plot_beam`
draws (a) snapshots of the beam in the world plane, coloured by time, and (b) the
deflection ``w(s, t)`` along the beam's arc length as a colour map (PNG, matplotlib Agg).
``python scripts/plot_beam.py RUN_DIR`` writes ``beam.png`` into a run folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ffplanner.errors import ConfigError
from ffplanner.model.flexible import beam_joints, beam_segments


@dataclass(frozen=True)
class BeamMotion:
    """The beam along a run.

    Attributes:
        t: node times (N,) [s].
        s: arc length of the points from the clamp (P,) [m].
        points: world positions (N, P, 3) [m].
        deflection: (N, P, 2) [m], the points' offsets across the beam in the clamp frame
            (its x and z axes; the straight beam lies along its −y axis).
    """

    t: np.ndarray
    s: np.ndarray
    points: np.ndarray
    deflection: np.ndarray


def beam_deflection(result, system) -> BeamMotion:
    """The beam's points and deflection at the nodes of ``result``.

    Raises:
        ConfigError: ``system`` is not a generated beam (no ``flex<i>`` joints and
            ``clamp``/``seg<i>``/``tip`` frames).
    """
    model = system.model
    names = ["clamp"] + [f"seg{i + 1}" for i in range(beam_segments(system))] + ["tip"]
    missing = [f for f in names if not model.existFrame(f)]
    if not beam_joints(system) or missing:
        raise ConfigError(
            f"system '{system.name}' is not a generated beam (missing frames {', '.join(missing) or '-'})",
            field="system",
            expected="a system written by ffplanner.model.flexible",
        )
    ids = [model.getFrameId(f) for f in names]
    data = model.createData()
    q = np.asarray(result.q)
    pts = np.empty((len(q), len(ids), 3))
    defl = np.empty((len(q), len(ids), 2))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        clamp = data.oMf[ids[0]]
        for j, fid in enumerate(ids):
            p = data.oMf[fid].translation
            pts[k, j] = p
            local = clamp.rotation.T @ (p - clamp.translation)
            defl[k, j] = local[0], local[2]
    # arc lengths from the straight configuration
    pin.framesForwardKinematics(model, data, system.q_rest)
    c0 = data.oMf[ids[0]].translation
    s = np.array([np.linalg.norm(data.oMf[f].translation - c0) for f in ids])
    return BeamMotion(np.asarray(result.t, dtype=float), s, pts, defl)


def plot_beam(result, system, path: str | Path, snapshots: int = 12) -> Path:
    """Write the beam figure to ``path`` (PNG, replaced only where ffplanner may,
    :func:`ffplanner.run.runfolder.output_file`). Returns ``path``."""
    import matplotlib

    from ffplanner.run.runfolder import output_file

    if matplotlib.get_backend().lower() != "agg":  # files only, never a window
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    bm = beam_deflection(result, system)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.2))
    cmap = plt.get_cmap("viridis")
    axes = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}.get(system.plane or "xy", (0, 1))
    span = max(float(bm.t[-1] - bm.t[0]), 1e-12)
    for k in np.unique(np.linspace(0, len(bm.t) - 1, snapshots).round().astype(int)):
        c = cmap((bm.t[k] - bm.t[0]) / span)
        ax0.plot(bm.points[k, :, axes[0]], bm.points[k, :, axes[1]], "-", color=c, lw=1.4)
        ax0.plot(bm.points[k, -1, axes[0]], bm.points[k, -1, axes[1]], "o", color=c, ms=3)
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel(f"{'xyz'[axes[0]]} [m]")
    ax0.set_ylabel(f"{'xyz'[axes[1]]} [m]")
    ax0.set_title("beam snapshots (colour: time)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(bm.t[0], bm.t[-1]))
    fig.colorbar(sm, ax=ax0, label="t [s]")
    w = bm.deflection[:, :, 0] * 1e3
    lim = max(float(np.max(np.abs(w))), 1e-12)
    im = ax1.pcolormesh(bm.t, bm.s, w.T, shading="nearest", cmap="coolwarm", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax1, label="deflection w [mm]")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("arc length s from the clamp [m]")
    ax1.set_title("deflection from the straight beam (clamp frame)")
    fig.tight_layout()
    path = Path(path)
    with output_file(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
