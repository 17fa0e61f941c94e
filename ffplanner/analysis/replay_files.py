"""Run folders of the replay: which system a run was planned with (and whether it
reproduces the run: :func:`check_consistency`, :func:`minimal_view`), and the files the
replay adds (``replay.json``, ``replay.png``); the replay itself is
:mod:`ffplanner.analysis.replay`."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ffplanner.errors import ConfigError, UnknownNameError
from ffplanner.model.system import System

if TYPE_CHECKING:  # result imports the accuracy estimate, which uses the replay
    from ffplanner.run.result import Result


@dataclass
class ReplayTrace:
    """What every replay engine returns: samples ``t`` (M,) [s], configurations ``q``
    (M, nq), velocities ``v`` (M, nv), applied controls ``u`` (M, nu), outputs ``y`` and
    desired ``y_des`` (M, ny) [m or rad], the components of each named output; ``stats``
    holds max/RMS per output. Each engine adds its ``options`` and ``summary``."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    y: np.ndarray
    y_des: np.ndarray
    output_labels: list[str]
    output_groups: dict[str, list[int]]
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """``y − y_des`` (M, ny) [m or rad]."""
        return self.y - self.y_des

    def max_deviation(self, output: str) -> float:
        """Max over time of the deviation norm of named output ``output`` [m or rad]."""
        outputs = self.stats.get("outputs", {})
        if output not in outputs:
            raise UnknownNameError("output", output, list(outputs))
        return float(outputs[output]["max"])


def gains(val, nu: int, name: str) -> np.ndarray:
    """A PD gain [N/m, N m/rad, or per second] as one value per actuator (nu,): a scalar
    is repeated.

    Raises:
        ConfigError: neither one value nor ``nu`` of them.
    """
    g = np.atleast_1d(np.asarray(val, dtype=float))
    if g.size == 1:
        return np.full(nu, float(g[0]))
    if g.size != nu:
        raise ConfigError(
            f"got {g.size} values", field=name, expected=f"one number or {nu} (one per actuator)"
        )
    return g


def check_gains(kp: Any, kd: Any) -> None:
    """The PD gains of a replay's options: finite and >= 0, a number or one per actuator
    (their count is checked against the system by :func:`gains`).

    Raises:
        ConfigError: naming ``kp`` or ``kd``.
    """
    for name, value in (("kp", kp), ("kd", kd)):
        val = np.atleast_1d(np.asarray(value, dtype=float))
        if not np.all(np.isfinite(val)) or np.any(val < 0):
            raise ConfigError(
                f"got {value!r}", field=name, expected="gains >= 0 (a number or one per actuator)"
            )


def deviation_stats(trace: ReplayTrace, system: System) -> dict[str, Any]:
    """Max, RMS and time of the max of the output deviation, per component (``labels``)
    and per named output (``outputs``: the norm of its components, with its unit)."""
    err = trace.error
    labels = {}
    for i, lab in enumerate(trace.output_labels):
        e = np.abs(err[:, i])
        labels[lab] = {
            "max": float(e.max()),
            "rms": float(np.sqrt(np.mean(e**2))),
            "t_max": float(trace.t[int(np.argmax(e))]),
        }
    units = {o.name: ("rad" if o.kind == "orientation" else "m") for o in system.outputs}
    outputs = {}
    for name, idx in trace.output_groups.items():
        e = np.linalg.norm(err[:, idx], axis=1)
        outputs[name] = {
            "max": float(e.max()),
            "rms": float(np.sqrt(np.mean(e**2))),
            "t_max": float(trace.t[int(np.argmax(e))]),
            "unit": units[name],
        }
    return {"labels": labels, "outputs": outputs}


class ReplayLike(Protocol):
    """What the replay files need of a replay (the project's :class:`~ffplanner.analysis.replay.
    ReplayResult` and the MuJoCo one alike): samples ``t`` [s], the output error per
    component (M, ny) [m or rad], the components of each named output, and its summary."""

    t: np.ndarray
    output_groups: dict[str, list[int]]
    stats: dict[str, Any]

    @property
    def error(self) -> np.ndarray: ...

    def summary(self) -> dict[str, Any]: ...


def system_for_run(
    run_dir: str | Path, task: str | Path | None = None, system_file: str | Path | None = None
):
    """The system (and reference, if known) a run folder was planned with.

    Looks, in order, at ``task`` (a task file), ``system_file``, the ``task`` and
    ``overrides`` recorded in the run's metadata (sweep cases record them), the
    recorded ``system_file``, and the ``system.yaml`` beside the run's URDF.

    Returns:
        ``(result, system, reference_or_None)``.

    Raises:
        ConfigError: no system can be found.
    """
    # imported here: result imports the accuracy estimate, which imports the replay
    from ffplanner.problem.task import load_task
    from ffplanner.run.result import Result

    run_dir = Path(run_dir)
    npz = run_dir / "result.npz"
    if not npz.is_file():
        raise ConfigError(
            "no result.npz in the run folder",
            file=run_dir,
            expected="a folder written by 'ffplanner plan' or 'ffplanner sweep'",
        )
    result = Result.load(npz)
    info = result.info
    if task is None and system_file is None and info.task:
        task = info.task
    if task is not None:
        t = load_task(task)
        overrides = info.overrides or {}
        if overrides:
            from ffplanner.problem.parameters import apply_parameters

            t = apply_parameters(t, overrides)
        steps = np.diff(result.t)
        if np.ptp(steps) <= 1e-9 * steps.max():
            problem = t.override(nodes=len(result.t)).problem
        else:  # a refined (non-uniform) grid: the reference on the run's own node times
            problem = t.problem.with_grid(result.t)
        return result, problem.system, problem.reference
    if system_file is None and info.system_file and Path(info.system_file).is_file():
        system_file = info.system_file
    if system_file is None and info.urdf:
        cand = Path(info.urdf).parent / "system.yaml"
        if cand.is_file():
            system_file = cand
    if system_file is None:
        raise ConfigError(
            "cannot tell which system this run was planned with",
            file=run_dir,
            expected="--task TASK or --system SYSTEM",
        )
    return result, System.from_file(system_file), None


def write_replay(
    run_dir: str | Path, replays: Mapping[str, ReplayLike], plot: bool = True, name: str = "replay"
) -> list[Path]:
    """Add ``replay.json`` (and ``replay.png``) to a run folder (``NAME.json``,
    ``NAME.png`` with ``name``, e.g. ``replay_mujoco`` for the MuJoCo replay).

    Each file is written under a temporary name and renamed, so it is complete or
    absent; nothing else in the folder is touched.

    Args:
        replays: named replays, e.g. ``{"feedforward": ..., "pd_only": ...}``.
    """
    run_dir = Path(run_dir)
    written = []
    from ffplanner.run.result import atomic_file  # see system_for_run

    doc = {name: r.summary() for name, r in replays.items()}
    path = run_dir / f"{name}.json"
    with atomic_file(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    written.append(path)
    if plot:
        png = run_dir / f"{name}.png"
        with atomic_file(png) as tmp_png:
            plot_replays(replays, tmp_png)
        written.append(png)
    return written


def plot_replays(replays: Mapping[str, ReplayLike], path: str | Path) -> None:
    """Deviation of each named output over time [mm], one line per replay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(replays.values()))
    groups = first.output_groups
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.4 * len(groups)), sharex=True, squeeze=False)
    for ax, (name, idx) in zip(axes[:, 0], groups.items(), strict=True):
        unit = "m" + first.stats.get("outputs", {}).get(name, {}).get("unit", "m")  # mm, mrad
        for label, r in replays.items():
            e = np.linalg.norm(r.error[:, idx], axis=1)
            ax.semilogy(r.t, np.maximum(e, 1e-12) * 1e3, label=f"{label} (max {e.max() * 1e3:.3g} {unit})")
        ax.set_ylabel(f"|{name} - {name}_d| [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Replay: output deviation from the desired path")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def check_consistency(system: System, result: Result, tol: float = 1e-6) -> float:
    """Check that ``system`` reproduces the planned dynamics at the nodes.

    Returns the max dynamics residual [N or N m] scaled by ``1 + max|A u|``.

    Raises:
        ConfigError: the names or sizes differ from the run, or the residual exceeds
            ``tol`` (the run was planned with other system data, or did not converge).
    """
    if system.joint_names != list(result.joint_names):
        raise ConfigError(
            f"the system's joints {system.joint_names} are not the run's {list(result.joint_names)}",
            field="system",
            expected="the system the run was planned with",
        )
    if list(system.actuated) != list(result.actuator_names):
        raise ConfigError(
            f"the system's actuators {system.actuated} are not the run's {list(result.actuator_names)}",
            field="system",
            expected="the system the run was planned with",
        )
    if system.output_labels() != list(result.output_names):
        raise ConfigError(
            f"the system's outputs {system.output_labels()} are not the run's {list(result.output_names)}",
            field="system",
            expected="the system the run was planned with",
        )
    res = np.array(
        [system.dynamics(result.q[k], result.v[k], result.qdd[k], result.u[k]) for k in range(len(result.t))]
    )
    if system.nlam:
        for k in range(len(result.t)):
            res[k] += system.closure(result.q[k])[1].T @ result.lam[k]
    scale = 1.0 + float(np.abs(result.u).max())
    worst = float(np.abs(res).max()) / scale
    if worst > tol:
        k = int(np.unravel_index(np.argmax(np.abs(res)), res.shape)[0])
        raise ConfigError(
            f"the system does not reproduce the planned dynamics: residual {worst:.3e} "
            f"(relative) at node {k}, t = {result.t[k]:.4f} s; the run was planned with other "
            "stiffness/damping/model data or did not converge",
            field="system",
            expected="the system (and sweep overrides) the run was planned with",
        )
    return worst


def minimal_view(result: Result, system: System) -> tuple[Result, bool]:
    """An absolute-coordinate run seen in the minimal coordinates of ``system``.

    The absolute formulation keeps every joint coordinate first in ``q``, so the
    minimal state is ``q[:, :nq]``, ``v[:, :nv]`` (see :mod:`ffplanner.model.absolute`). The
    replay then runs on the minimal tree with Pinocchio's ABA: a fully independent
    model. Returns ``(result, False)`` unchanged for a minimal-coordinate run.

    Raises:
        ConfigError: the run's coordinates do not fit ``system``.
    """
    if result.q.shape[1] == system.nq and result.v.shape[1] == system.nv:
        return result, False
    if (
        result.info.formulation != "absolute"
        or result.q.shape[1] < system.nq
        or list(result.joint_names) != system.joint_names
    ):
        raise ConfigError(
            f"the run has {result.q.shape[1]} coordinates, the system {system.nq}",
            field="system",
            expected="the system the run was planned with",
        )
    from dataclasses import replace

    nq, nv = system.nq, system.nv
    n = len(result.t)
    return replace(
        result,
        q=result.q[:, :nq].copy(),
        v=result.v[:, :nv].copy(),
        qdd=result.qdd[:, :nv].copy(),
        a=result.a[:, :nv].copy(),
        lam=np.zeros((n, 0)),
        coordinate_names=system.coordinate_names,
        passive_index=[int(i) for i in system.passive_v],
    ), True
