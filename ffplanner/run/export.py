"""Export of a plan at a controller's rate: CSV, a ROS 2 bag, NPZ, JSON.

The plan lives on its (possibly non-uniform) node grid; a controller wants samples at
a fixed rate. The resampling matches the transcription (README, "Export and MuJoCo"):

- ``q`` and ``v`` by **cubic Hermite** interpolation on each interval, with slopes
  ``v`` and ``qdd`` (as :meth:`ffplanner.run.result.Result.sample`); on Lie groups
  (continuous joints, floating bases) in the tangent space at ``q_k``,
  ``q = q_k ⊕ d(s)``;
- ``u`` and the acceleration ``qdd`` **piecewise linearly**: the generalized-α rows
  pair ``u_k`` with ``qdd_k`` at the nodes only, and the replay applies ``u``
  piecewise linearly, so a controller that receives the linear interpolant gets what
  was verified.

Samples are at ``t = i / rate`` from 0 to ``T`` inclusive (when ``T`` is not a
multiple of the period, a last sample at ``T`` is added). Configurations are written
as one number per velocity coordinate: continuous joints (``(cos, sin)`` in ``q``) as
the angle ``atan2(sin, cos)`` [rad], unwrapped along the samples; a free-flyer base as
``x, y, z`` [m] and roll, pitch, yaw [rad] of its rotation; a planar base as ``x, y``
[m] and its angle [rad]; a spherical joint as roll, pitch, yaw [rad].

Every file is written under a temporary name and renamed into place (complete or
absent); an existing output is replaced only with ``force=True`` (and a folder only if
it is a rosbag2 folder).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ffplanner.errors import ConfigError, OutputError
from ffplanner.run.export_formats import WRITERS, Table
from ffplanner.run.runfolder import io_error, signals_blocked, temp_name

if TYPE_CHECKING:
    from ffplanner.model.system import System
    from ffplanner.run.result import Result

__all__ = [
    "FORMATS",
    "MAX_SAMPLES",
    "ExportOptions",
    "Table",
    "sample_at_rate",
    "write_export",
    "export_run",
]

FORMATS = tuple(WRITERS)
#: most samples one export may hold (rows x columns stays within a few hundred MB)
MAX_SAMPLES = 5_000_000
#: the topic of the trajectory in the bag (what a joint_trajectory_controller subscribes to)


@dataclass(frozen=True)
class ExportOptions:
    """What to export.

    Attributes:
        rate: sample rate [Hz], > 0.
        format: one of :data:`FORMATS`.
        force: replace an existing output (a file, or a rosbag2 folder).
    """

    rate: float
    format: str = "csv"
    force: bool = False

    def __post_init__(self) -> None:
        r = self.rate
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise ConfigError(f"got {r!r}", field="--rate", expected="a sample rate > 0 Hz")
        if self.format not in FORMATS:
            raise ConfigError(
                f"got {self.format!r}", field="--format", expected="one of " + ", ".join(FORMATS)
            )
        if not isinstance(self.force, bool):
            raise ConfigError(f"got {self.force!r}", field="force", expected="true or false")


# ------------------------------------------------------------------ sampling
def sample_times(t0: float, t1: float, rate: float) -> np.ndarray:
    """``t0 + i / rate`` for ``i = 0 …`` up to ``t1`` inclusive [s] (``t1`` appended when
    the horizon is not a multiple of the period)."""
    span = t1 - t0
    n = int(math.floor(span * rate + 1e-9))
    if n + 1 > MAX_SAMPLES:
        raise ConfigError(
            f"{n + 1} samples at {rate:g} Hz over {span:g} s",
            field="--rate",
            expected=f"at most {MAX_SAMPLES} samples",
        )
    t = t0 + np.arange(n + 1) / rate
    if t1 - t[-1] > 1e-9 * max(1.0, abs(t1)):
        t = np.append(t, t1)
    t[-1] = min(t[-1], t1)
    return t


def _joint_columns(model: pin.Model, j: int, name: str) -> tuple[list[str], list[str], list[str]]:
    """Names of the q columns, the v columns and the q units of joint ``j``."""
    jm = model.joints[j]
    short = jm.shortname()
    nq, nv = jm.nq, jm.nv
    lin = "Prismatic" in short or short.startswith("JointModelP") and "Planar" not in short
    if nq == nv:
        cols = [name] if nv == 1 else [f"{name}[{i}]" for i in range(nv)]
        return cols, cols, ["m" if lin else "rad"] * nv
    vcols = [name] if nv == 1 else [f"{name}[{i}]" for i in range(nv)]
    if nq == 2 and nv == 1:
        return [name], vcols, ["rad"]
    if "FreeFlyer" in short:
        return (
            [f"{name}.{c}" for c in ("x", "y", "z", "roll", "pitch", "yaw")],
            vcols,
            ["m"] * 3 + ["rad"] * 3,
        )
    if "Planar" in short:
        return [f"{name}.{c}" for c in ("x", "y", "theta")], vcols, ["m", "m", "rad"]
    if "Spherical" in short:
        return [f"{name}.{c}" for c in ("roll", "pitch", "yaw")], vcols, ["rad"] * 3
    raise ConfigError(
        f"joint '{name}' ({short}, nq = {nq}, nv = {nv}) has no angle form",
        field="joints",
        expected="revolute, prismatic, continuous, planar, spherical or free-flyer joints",
    )


def _to_angles(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Configurations (M, nq) as one number per velocity coordinate (M, nv), unwrapped."""
    out = np.empty((len(q), model.nv))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        iq, iv, nq, nv = jm.idx_q, jm.idx_v, jm.nq, jm.nv
        x = q[:, iq : iq + nq]
        if nq == nv:
            out[:, iv : iv + nv] = x
        elif nq == 2:
            out[:, iv] = np.unwrap(np.arctan2(x[:, 1], x[:, 0]))
        elif nq == 7:  # free flyer: x y z, quaternion (x y z w)
            out[:, iv : iv + 3] = x[:, :3]
            out[:, iv + 3 : iv + 6] = np.unwrap(
                np.array(
                    [
                        pin.rpy.matrixToRpy(
                            pin.Quaternion(r[6], r[3], r[4], r[5]).normalized().toRotationMatrix()
                        )
                        for r in x
                    ]
                ),
                axis=0,
            )
        elif nq == 4 and nv == 3 and "Planar" in jm.shortname():  # x y cos sin
            out[:, iv : iv + 2] = x[:, :2]
            out[:, iv + 2] = np.unwrap(np.arctan2(x[:, 3], x[:, 2]))
        else:  # spherical: quaternion
            out[:, iv : iv + 3] = np.unwrap(
                np.array(
                    [
                        pin.rpy.matrixToRpy(
                            pin.Quaternion(r[3], r[0], r[1], r[2]).normalized().toRotationMatrix()
                        )
                        for r in x
                    ]
                ),
                axis=0,
            )
    return out


def sample_at_rate(result: Result, system: System, rate: float) -> Table:
    """Resample ``result`` at ``rate`` [Hz] (cubic Hermite ``q, v``; linear ``u, qdd``).

    Args:
        result: a plan in the minimal coordinates of ``system`` (see
            :func:`ffplanner.analysis.replay.minimal_view` for absolute-coordinate runs).
        system: the system it was planned for (joint types and units).
    """
    model = system.model
    if result.q.shape[1] != model.nq or result.v.shape[1] != model.nv:
        raise ConfigError(
            f"the run has {result.q.shape[1]} coordinates, the system {model.nq}",
            field="system",
            expected="the system the run was planned with",
        )
    tk = np.asarray(result.t, dtype=float)
    t = sample_times(float(tk[0]), float(tk[-1]), rate)
    k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    h = (tk[k + 1] - tk[k])[:, None]
    s = (t - tk[k])[:, None] / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    Q, V, QDD, U = result.q, result.v, result.qdd, result.u
    if system.is_euclidean:
        q = h00 * Q[k] + h10 * h * V[k] + h01 * Q[k + 1] + h11 * h * V[k + 1]
    else:  # on the group: q = q_k ⊕ d(s), d the Hermite interpolant in the tangent space
        dq = np.array([pin.difference(model, Q[i], Q[i + 1]) for i in range(len(tk) - 1)])
        d = h10 * h * V[k] + h01 * dq[k] + h11 * h * V[k + 1]
        q = np.array([pin.integrate(model, Q[ki], di) for ki, di in zip(k, d, strict=True)])
    v = h00 * V[k] + h10 * h * QDD[k] + h01 * V[k + 1] + h11 * h * QDD[k + 1]
    a = (1 - s) * QDD[k] + s * QDD[k + 1]
    u = (1 - s) * U[k] + s * U[k + 1]
    q_names, v_names, units = [], [], {"t": "s"}
    v_units = []
    for j in range(1, model.njoints):
        qc, vc, qu = _joint_columns(model, j, model.names[j])
        q_names += qc
        v_names += vc
        for c, un in zip(qc, qu, strict=True):
            units[f"q.{c}"] = un
        lin = [un == "m" for un in qu] if len(qu) == len(vc) else [False] * len(vc)
        v_units += ["m" if x else "rad" for x in lin]
    for c, un in zip(v_names, v_units, strict=True):
        units[f"v.{c}"] = f"{un}/s"
        units[f"a.{c}"] = f"{un}/s^2"
    act_cols = [v_names.index(j) for j in system.actuated]
    for n, col in zip(system.actuated, act_cols, strict=True):
        units[f"u.{n}"] = "N" if v_units[col] == "m" else "N m"
    return Table(
        t=t - tk[0],
        u=u,
        q=_to_angles(model, q),
        v=v,
        a=a,
        actuator_names=list(system.actuated),
        q_names=q_names,
        v_names=v_names,
        units=units,
        actuated_columns=act_cols,
        rate=float(rate),
    )


# ------------------------------------------------------------------- writing
def _check_out(path: Path, force: bool, folder: bool) -> None:
    """Refuse an output that exists (without ``force``) or that may not be replaced."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        parent = path.parent
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"--out {path}: {parent} is not a folder", path=path) from None
        return
    except OSError as exc:
        raise io_error(exc, path, "inspect") from None
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(
            f"--out {path} is a symbolic link; links are not followed: choose a "
            "new path; nothing was changed",
            path=path,
        )
    if not force:
        raise OutputError(f"--out {path} exists; pass --force to replace it; nothing was changed", path=path)
    if folder:
        if not stat.S_ISDIR(st.st_mode) or not _is_bag(path):
            raise OutputError(
                f"--out {path} exists and is not a rosbag2 folder (metadata.yaml "
                "and .db3/.mcap files only); even with --force only a bag is "
                "replaced: choose a new path; nothing was changed",
                path=path,
            )
    elif not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"--out {path} exists and is not a regular file; choose a new path; nothing was changed",
            path=path,
        )


def _is_bag(path: Path) -> bool:
    try:
        names = [e.name for e in os.scandir(path)]
    except OSError:
        return False
    return "metadata.yaml" in names and all(
        n == "metadata.yaml" or n.endswith((".db3", ".mcap", ".db3-shm", ".db3-wal")) for n in names
    )


def write_export(
    table: Table, out: str | Path, fmt: str, force: bool = False, source: str | None = None
) -> Path:
    """Write ``table`` to ``out`` as ``fmt`` (one of :data:`FORMATS`), atomically.

    Raises:
        OutputError: ``out`` exists (without ``force``), is a link, or a folder other
            than a rosbag2 folder, or an I/O error, naming the path.
    """
    out = Path(out)
    if fmt not in FORMATS:
        raise ConfigError(f"got {fmt!r}", field="--format", expected="one of " + ", ".join(FORMATS))
    _check_out(out, force, folder=fmt == "ros2")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(exc, out.parent, "create") from None
    tmp = out.parent / temp_name(out.name)
    try:
        try:
            built = tmp
            if fmt == "ros2":  # the bag is built as tmp/<name>: its .db3 carries the final name
                os.mkdir(tmp, 0o755)
                built = tmp / out.name
            WRITERS[fmt](table, built, source)
            with signals_blocked():
                _check_out(out, force, folder=fmt == "ros2")  # it may have changed meanwhile
                _swap(built, out)
        except OSError as exc:
            raise io_error(exc, out) from None
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                tmp.unlink()
    return out


def _swap(tmp: Path, out: Path) -> None:
    if tmp.is_dir() and os.path.lexists(out):  # a bag folder: move the old one aside first
        old = out.parent / temp_name(out.name, "ffplanner-old")
        os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old, out)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)


# ----------------------------------------------------------------- one call
def export_run(
    run_dir: str | Path,
    options: ExportOptions,
    out: str | Path,
    task: str | Path | None = None,
    system_file: str | Path | None = None,
) -> Table:
    """Resample the run in ``run_dir`` at ``options.rate`` and write ``out``.

    Returns the written table. Raises ConfigError (no run, no system), OutputError.
    """
    from ffplanner.analysis.replay import minimal_view
    from ffplanner.analysis.replay_files import system_for_run

    _check_out(Path(out), options.force, folder=options.format == "ros2")  # before any work
    result, system, _ = system_for_run(run_dir, task=task, system_file=system_file)
    result, _ = minimal_view(result, system)
    table = sample_at_rate(result, system, options.rate)
    write_export(table, out, options.format, options.force, source=str(run_dir))
    return table
