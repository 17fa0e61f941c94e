"""Paper-style plots of one run or several comparable runs (PNG, matplotlib Agg).

Four figures, as in Bastos, Seifried & Brüls (2013):

- ``servo_errors.png``: ``|y - y_d|`` per output component vs time, log scale [m];
- ``joints.png``: the joint coordinates vs time [m or rad];
- ``phase.png``: the passive joints' phase diagram (β, β̇) with start and end marked
  (and where the motion starts and ends);
- ``controls.png``: the controls vs time [N or N m].

In the time plots the pre-actuation ``[t0, t0 + pre]`` and post-actuation
``[t0 + pre + motion, T]`` intervals (``result.info``) are shaded. Several results
overlay in the same axes (one colour per run), e.g. for ρ∞ studies.

matplotlib is imported lazily, with the non-interactive Agg backend.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ffplanner.run.result import Result

_log = logging.getLogger(__name__)

#: error floor for the log-scale servo-error plot (exact zeros cannot be drawn) [m]
ERROR_FLOOR = 1e-17
PLOTS = ("servo_errors", "joints", "phase", "controls")


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _joint_types(result: Result) -> dict[str, str]:
    """URDF joint types by name (``prismatic``, ``revolute``, ...), {} if unreadable."""
    urdf = result.info.urdf
    try:
        root = ET.parse(str(urdf)).getroot() if urdf else None
    except (OSError, ET.ParseError):
        root = None
    if root is None:
        return {}
    return {
        name: kind
        for j in root.iter("joint")
        if (name := j.get("name")) is not None and (kind := j.get("type")) is not None
    }


def _unit(types: dict[str, str], joint: str, kind: str) -> str:
    """Unit of a joint's coordinate (kind ``q``), velocity (``v``) or effort (``u``)."""
    t = types.get(joint)
    if t is None:  # e.g. absolute coordinates "<link>.theta"
        if joint.endswith(("theta", "angle")):
            t = "revolute"
        elif joint.endswith((".x", ".y", ".z")):
            t = "prismatic"
    if t == "prismatic":
        return {"q": "m", "v": "m/s", "u": "N"}[kind]
    if t in ("revolute", "continuous"):
        return {"q": "rad", "v": "rad/s", "u": "N m"}[kind]
    return {"q": "m or rad", "v": "m/s or rad/s", "u": "N or N m"}[kind]


def _shade(ax, result: Result) -> None:
    """Shade the pre- and post-actuation intervals of ``result``."""
    m = result.info
    if m.motion is None:
        return
    t0 = float(result.t[0])
    start, end = t0 + m.pre, t0 + m.pre + m.motion
    if m.pre > 0:
        ax.axvspan(t0, start, color="0.85", alpha=0.5, lw=0, zorder=0)
    if m.post > 0:
        ax.axvspan(end, float(result.t[-1]), color="0.85", alpha=0.5, lw=0, zorder=0)


def _grid(n: int, plt, width: float = 7.0, row: float = 1.9):
    fig, axes = plt.subplots(n, 1, figsize=(width, max(2.6, row * n + 0.6)), sharex=True, squeeze=False)
    return fig, list(axes[:, 0])


def _styles(results: Sequence[Result], labels: Sequence[str] | None) -> list[tuple[str, str]]:
    labels = (
        list(labels)
        if labels is not None
        else ([""] if len(results) == 1 else [f"run {i + 1}" for i in range(len(results))])
    )
    colors = [f"C{i % 10}" for i in range(len(results))]
    return list(zip(colors, labels, strict=True))


def _caption(results: Sequence[Result]) -> str:
    if len(results) == 1:
        r = results[0]
        return f"{r.info.problem or ''}: N = {len(r.t)}, rho_inf = {r.info.rho_inf}, J = {r.objective:.6g}"
    return "shaded: pre-/post-actuation of the first run"


def _column(names: Sequence[str], name: str) -> int | None:
    """Index of ``name`` in ``names`` (runs overlay by name: a run lacking it is left out)."""
    try:
        return list(names).index(name)
    except ValueError:
        return None


def servo_error_figure(results: Sequence[Result], labels: Sequence[str] | None = None):
    """``|y - y_d|`` [m] per output component vs time, log scale."""
    plt = _pyplot()
    names = results[0].output_names
    fig, axes = _grid(len(names), plt)
    for (color, label), r in zip(_styles(results, labels), results, strict=True):
        err = np.maximum(np.abs(r.y - r.y_des), ERROR_FLOOR)
        for i, ax in enumerate(axes):
            j = _column(r.output_names, names[i])
            if j is not None:
                ax.semilogy(r.t, err[:, j], color=color, label=label or None)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"|{names[i]} err| [m]")
        _shade(ax, results[0])
        ax.grid(True, which="major", alpha=0.3)
    return _finish_time_figure(
        fig, axes, results, f"servo-constraint errors ({_caption(results)}; zeros at {ERROR_FLOOR:g} m)"
    )


def _joint_layout(result: Result, types: dict[str, str]) -> list[tuple[str, int, int]] | None:
    """``(joint, nq, nv)`` in model order from the coordinate names (``joint[i]`` for
    multi-DOF joints) and the URDF types (a continuous joint stores cos, sin); ``None``
    when the widths do not add up to ``q``'s."""
    nv_of: dict[str, int] = {}
    for name in result.coordinate_names:
        nv_of[name.split("[", 1)[0]] = nv_of.get(name.split("[", 1)[0], 0) + 1
    layout = []
    for joint, nv in nv_of.items():
        nq = {1: 2 if types.get(joint) == "continuous" else 1, 3: 4, 6: 7}.get(nv, nv)
        layout.append((joint, nq, nv))
    return layout if sum(nq for _, nq, _ in layout) == result.q.shape[1] else None


def joint_series(result: Result) -> tuple[list[str], np.ndarray, list[str], list[str]]:
    """What ``joints.png`` plots: one series per velocity coordinate, as angles and
    positions a reader knows.

    A continuous joint's (cos, sin) becomes its angle (unwrapped), a planar base
    ``(x, y, cos θ, sin θ)`` becomes ``x, y, θ``, a free-flyer ``(p, quaternion)`` its
    position and roll-pitch-yaw angles (unwrapped); 1-DOF joints are plotted as stored.

    Returns:
        ``(labels, values (N, nv), units, joints)``: per series its label, unit
        (``m``, ``rad``, ...) and the joint it belongs to.
    """
    types = _joint_types(result)
    q = result.q
    if q.shape[1] == len(result.coordinate_names):  # nq = nv: as stored
        names = list(result.coordinate_names)
        return names, q.copy(), [_unit(types, n, "q") for n in names], names
    layout = _joint_layout(result, types)
    if layout is None:
        _log.warning(
            "joints.png: the coordinates (nq = %d) do not match the joints; "
            "plotting the first %d columns as stored",
            q.shape[1],
            len(result.coordinate_names),
        )
        names = list(result.coordinate_names)
        n = min(q.shape[1], len(names))
        return names[:n], q[:, :n].copy(), [_unit(types, x, "q") for x in names[:n]], names[:n]
    labels, cols, units, joints = [], [], [], []
    iq = 0
    for joint, nq, nv in layout:
        block = q[:, iq : iq + nq]
        iq += nq
        if nq == nv:
            series = [
                (joint if nv == 1 else f"{joint}[{i}]", block[:, i], _unit(types, joint, "q"))
                for i in range(nv)
            ]
        elif (nq, nv) == (2, 1):
            series = [(joint, np.unwrap(np.arctan2(block[:, 1], block[:, 0])), "rad")]
        elif (nq, nv) == (4, 3):
            series = [
                (f"{joint}.x", block[:, 0], "m"),
                (f"{joint}.y", block[:, 1], "m"),
                (f"{joint}.theta", np.unwrap(np.arctan2(block[:, 3], block[:, 2])), "rad"),
            ]
        else:  # free-flyer: x, y, z, quaternion (x, y, z, w)
            import pinocchio as pin

            rpy = np.array(
                [
                    pin.rpy.matrixToRpy(
                        pin.Quaternion(float(w), float(x), float(y), float(z)).normalized().toRotationMatrix()
                    )
                    for x, y, z, w in block[:, 3:7]
                ]
            )
            rpy = np.unwrap(rpy, axis=0)
            series = [(f"{joint}.{a}", block[:, i], "m") for i, a in enumerate("xyz")]
            series += [(f"{joint}.{a}", rpy[:, i], "rad") for i, a in enumerate(("roll", "pitch", "yaw"))]
        for lab, val, unit in series:
            labels.append(lab)
            cols.append(val)
            units.append(unit)
            joints.append(joint)
    return labels, np.column_stack(cols), units, joints


def joint_figure(results: Sequence[Result], labels: Sequence[str] | None = None):
    """The joint coordinates vs time (one axis per velocity coordinate; angles of
    continuous joints and the base pose of floating bases, see :func:`joint_series`)."""
    plt = _pyplot()
    series = [joint_series(r) for r in results]
    names, _, units, joints = series[0]
    fig, axes = _grid(len(names), plt)
    for (color, label), r, (rn, rv, _, _) in zip(_styles(results, labels), results, series, strict=True):
        for i, ax in enumerate(axes):
            j = _column(rn, names[i])
            if j is not None:
                ax.plot(r.t, rv[:, j], color=color, label=label or None)
    passive = set(results[0].passive_names)
    for i, ax in enumerate(axes):
        tag = " (passive)" if joints[i] in passive else ""
        ax.set_ylabel(f"{names[i]}{tag}\n[{units[i]}]", fontsize=8)
        _shade(ax, results[0])
        ax.grid(True, alpha=0.3)
    return _finish_time_figure(fig, axes, results, f"joint coordinates ({_caption(results)})")


def control_figure(results: Sequence[Result], labels: Sequence[str] | None = None):
    """The controls ``u`` vs time (one axis per actuator)."""
    plt = _pyplot()
    names = results[0].actuator_names
    types = _joint_types(results[0])
    fig, axes = _grid(max(len(names), 1), plt)
    for (color, label), r in zip(_styles(results, labels), results, strict=True):
        for i, ax in enumerate(axes):
            j = _column(r.actuator_names, names[i]) if names else None
            if j is not None:
                ax.plot(r.t, r.u[:, j], color=color, label=label or None)
    for i, ax in enumerate(axes):
        if i < len(names):
            ax.set_ylabel(f"u {names[i]}\n[{_unit(types, names[i], 'u')}]", fontsize=8)
        _shade(ax, results[0])
        ax.grid(True, alpha=0.3)
    return _finish_time_figure(fig, axes, results, f"controls ({_caption(results)})")


def phase_data(result: Result) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The phase-diagram data: ``{passive joint: (β (N,), β̇ (N,))}`` [rad, rad/s or m, m/s]."""
    beta, beta_dot = result.beta, result.beta_dot
    return {name: (beta[:, i].copy(), beta_dot[:, i].copy()) for i, name in enumerate(result.passive_names)}


def _motion_nodes(result: Result) -> tuple[int, int] | None:
    m = result.info
    if m.motion is None:
        return None
    t0 = float(result.t[0])
    start, end = t0 + m.pre, t0 + m.pre + m.motion
    return int(np.argmin(np.abs(result.t - start))), int(np.argmin(np.abs(result.t - end)))


def phase_figure(results: Sequence[Result], labels: Sequence[str] | None = None):
    """Phase diagram (β, β̇) of every passive joint: one axis each; the trajectory is the
    first line of each run in its axis, start (o) and end (s) marked, motion start (>)
    and end (<) marked."""
    plt = _pyplot()
    names = results[0].passive_names
    types = _joint_types(results[0])
    n = max(len(names), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.2), squeeze=False)
    axes = list(axes[0])
    for (color, label), r in zip(_styles(results, labels), results, strict=True):
        data = phase_data(r)
        nodes = _motion_nodes(r)
        for ax, name in zip(axes, names, strict=False):
            if name not in data:
                continue
            b, bd = data[name]
            ax.plot(b, bd, color=color, label=label or None)
            ax.plot(
                b[0], bd[0], "o", color=color, mfc="white", ms=7, label="start" if r is results[0] else None
            )
            ax.plot(b[-1], bd[-1], "s", color=color, ms=6, label="end" if r is results[0] else None)
            if nodes is not None:
                ax.plot(
                    b[nodes[0]],
                    bd[nodes[0]],
                    ">",
                    color=color,
                    ms=6,
                    label="motion starts" if r is results[0] else None,
                )
                ax.plot(
                    b[nodes[1]],
                    bd[nodes[1]],
                    "<",
                    color=color,
                    ms=6,
                    label="motion ends" if r is results[0] else None,
                )
    for ax, name in zip(axes, names, strict=False):
        ax.set_xlabel(f"β = {name} [{_unit(types, name, 'q')}]")
        ax.set_ylabel(f"β̇ [{_unit(types, name, 'v')}]")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.axvline(0, color="0.6", lw=0.6)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"phase diagram of passive joint {name}", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    if not names:
        axes[0].text(0.5, 0.5, "no passive joints", ha="center", va="center", transform=axes[0].transAxes)
    fig.tight_layout()
    return fig


def accuracy_figure(results: Sequence[Result], labels: Sequence[str] | None = None):
    """The estimated output error along ``t`` per output [m or rad] with the tolerance, and
    the grid's steps ``h_k`` [s] (where refinement put the nodes); ``None`` when no result
    carries an accuracy report."""
    plt = _pyplot()
    rated = [
        (st, r, r.accuracy)
        for st, r in zip(_styles(results, labels), results, strict=True)
        if r.accuracy is not None
    ]
    if not rated:
        return None
    fig, axes = _grid(2, plt)
    for (color, label), r, acc in rated:
        names = list(acc.estimated_output_error)
        for j, name in enumerate(names):
            axes[0].semilogy(
                r.t,
                np.maximum(acc.error[:, j], ERROR_FLOOR),
                color=color,
                linestyle=("-", "--", ":", "-.")[j % 4],
                label=f"{label + ': ' if label else ''}{name}",
            )
        if acc.tolerance > 0:
            # a short position path has its own, tighter tolerance (one line per value)
            for tol in sorted({acc.output_target.get(n, acc.tolerance) for n in names}):
                axes[0].axhline(tol, color="0.4", linewidth=0.8, linestyle="--")
        h = np.diff(r.t)
        axes[1].semilogy(0.5 * (r.t[1:] + r.t[:-1]), h, color=color, label=label or None)
    axes[0].set_ylabel("estimated error [m, rad]")
    axes[0].legend(fontsize=7, loc="best")
    axes[1].set_ylabel("step h [s]")
    for ax in axes:
        _shade(ax, results[0])
        ax.grid(True, which="major", alpha=0.3)
    acc = rated[0][2]
    return _finish_time_figure(
        fig,
        axes,
        [r for _, r, _ in rated],
        f"accuracy estimate ({acc.propagation} propagation; N = {acc.nodes_initial} -> "
        f"{acc.nodes}, {acc.grid} grid; dashed: tolerance)",
    )


def _finish_time_figure(fig, axes, results: Sequence[Result], title: str):
    """Time axis label, title, legend (for overlays) and layout of a stacked time plot."""
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(title, fontsize=9)
    _legend(axes[0], results)
    fig.tight_layout()
    return fig


def _legend(ax, results: Sequence[Result]) -> None:
    if len(results) > 1:
        ax.legend(fontsize=7, loc="best")


FIGURES = {
    "servo_errors": servo_error_figure,
    "joints": joint_figure,
    "phase": phase_figure,
    "controls": control_figure,
    "accuracy": accuracy_figure,
}


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (complete or absent); returns the path."""
    from ffplanner.run.result import atomic_file

    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return Path(path)


def plot_runs(
    folder: Path, results: Sequence[Result], labels: Sequence[str] | None = None, dpi: int = 110
) -> list[Path]:
    """Write the four PNGs for one result or an overlay of several into ``folder``.

    Returns the paths written (``servo_errors.png``, ``joints.png``, ``phase.png``,
    ``controls.png``, and ``accuracy.png`` for results with an accuracy report).
    """
    if not results:
        raise ValueError("plot_runs needs at least one result")
    plt = _pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, make in FIGURES.items():
        fig = make(results, labels)
        if fig is None:
            continue
        try:
            out.append(save_figure(fig, folder / f"{name}.png", dpi))
        finally:
            plt.close(fig)
    return out


def write_plots(folder: Path, result: Result) -> list[Path]:
    """Write the plots of ``result`` into ``folder`` (called by ``ffplanner plan``)."""
    return plot_runs(folder, [result])
