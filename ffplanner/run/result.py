"""The result of a plan: trajectories, controls, status, history, timings, residuals.

``save``/``load`` use a plain ``.npz`` (no pickle); :func:`write_run` writes a run
folder atomically (everything goes to a temporary folder that is renamed at the end).
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ffplanner.analysis.accuracy_report import AccuracyReport
from ffplanner.analysis.refine import hermite
from ffplanner.errors import FFPlannerError
from ffplanner.run.result_check import check_result, open_result, read_info
from ffplanner.run.run_info import RunInfo
from ffplanner.run.runfolder import output_file, output_folder, temp_name
from ffplanner.solvers.sqp import Iteration, Status

_ARRAYS = ("t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des")


@dataclass
class Result:
    """A planned feed-forward.

    Arrays (N nodes): ``t`` (N,) [s]; ``q`` (N, nq); ``v``, ``qdd``, ``a`` (N, nv);
    ``lam`` (N, m); ``u`` (N, nu) [N or N m]; ``y``, ``y_des`` (N, ny) [m].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qdd: np.ndarray
    a: np.ndarray
    lam: np.ndarray
    u: np.ndarray
    y: np.ndarray
    y_des: np.ndarray
    joint_names: list[str]
    coordinate_names: list[str]
    actuator_names: list[str]
    output_names: list[str]
    passive_names: list[str]
    passive_index: list[int]
    status: Status
    iterations: int
    objective: float
    history: list[Iteration] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    residuals: dict[str, float] = field(default_factory=dict)
    info: RunInfo = field(default_factory=RunInfo)
    accuracy: AccuracyReport | None = None

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def beta(self) -> np.ndarray:
        """Passive joint coordinates (N, n_passive) [rad or m]. Where ``nq ≠ nv`` (continuous
        joints) the displacement from rest recorded at planning time (``info.beta``)."""
        if self.q.shape[1] == self.v.shape[1]:
            return self.q[:, self.passive_index]
        return np.asarray(self.info.beta, dtype=float).reshape(len(self.t), -1)

    @property
    def beta_dot(self) -> np.ndarray:
        return self.v[:, self.passive_index]

    def sample(self, t: float | np.ndarray) -> dict[str, np.ndarray]:
        """Values at times ``t`` [s]: ``q``, ``v`` by cubic Hermite (Euclidean ``q``),
        the rest by linear interpolation. Times outside ``[0, T]`` are clamped."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        h = self.t[k + 1] - self.t[k]
        s = ((t - self.t[k]) / h)[:, None]
        out: dict[str, np.ndarray] = {}
        for name in ("qdd", "a", "lam", "u", "y", "y_des"):
            arr = getattr(self, name)
            out[name] = (1 - s) * arr[k] + s * arr[k + 1]
        h2 = h[:, None]
        if self.q.shape[1] == self.v.shape[1]:
            out["q"] = hermite(self.q[k], self.q[k + 1], self.v[k], self.v[k + 1], s, h2)
        else:
            out["q"] = (1 - s) * self.q[k] + s * self.q[k + 1]
        out["v"] = hermite(self.v[k], self.v[k + 1], self.qdd[k], self.qdd[k + 1], s, h2)
        return out

    # -------------------------------------------------------------- summary
    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` content."""
        out = {
            "objective": self.objective,
            "iterations": self.iterations,
            "converged": self.converged,
            "status": self.status.value,
            **self.residuals,
            **self.timings,
            **self.info.as_dict(),
        }
        if self.accuracy is not None:
            out["accuracy"] = self.accuracy.as_dict()
        return jsonable(out)

    # ------------------------------------------------------------- save/load
    def save(self, path: str | Path) -> None:
        """Write ``result.npz`` (arrays, names, history, metadata as JSON text)."""
        path = Path(path)
        hist = np.array(
            [[getattr(h, f) for f in Iteration.__dataclass_fields__] for h in self.history], dtype=float
        ).reshape(len(self.history), len(Iteration.__dataclass_fields__))
        record = {
            "joint_names": self.joint_names,
            "coordinate_names": self.coordinate_names,
            "actuator_names": self.actuator_names,
            "output_names": self.output_names,
            "passive_names": self.passive_names,
            "passive_index": self.passive_index,
            "status": self.status.value,
            "iterations": self.iterations,
            "objective": self.objective,
            "timings": self.timings,
            "residuals": self.residuals,
            "meta": self.info.as_dict(),
            "accuracy": None if self.accuracy is None else self.accuracy.as_dict(),
        }
        extra: dict[str, Any] = {} if self.accuracy is None else {"accuracy_error": self.accuracy.error}
        tmp = path.with_name(temp_name(path.stem, suffix=".npz"))  # unique: no collisions
        try:
            np.savez(
                tmp,
                **{k: getattr(self, k) for k in _ARRAYS},
                history=hist,
                history_fields=np.array(list(Iteration.__dataclass_fields__)),
                joint_names=np.array(self.joint_names),
                output_names=np.array(self.output_names),
                actuator_names=np.array(self.actuator_names),
                info=np.array(json.dumps(jsonable(record))),
                **extra,
            )
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a ``result.npz`` written by :meth:`save` (no pickle), checked before use by
        :mod:`ffplanner.run.result_check` (sizes before decompression, members, dtypes,
        shapes, finiteness, metadata types).

        Raises:
            FFPlannerError: the file is unreadable, damaged or not a result, naming what.
        """
        path = Path(path)
        try:
            with open_result(path) as z:
                arrays = {k: z[k] for k in _ARRAYS}
                info = read_info(path, z)
                run_info = check_result(path, z, info)
                fields = [str(f) for f in z["history_fields"]]
                hist = z["history"]
                acc_error = z["accuracy_error"] if "accuracy_error" in z.files else None
        except (OSError, KeyError, ValueError) as exc:
            raise FFPlannerError(f"{path}: not a readable ffplanner result ({exc})") from None
        history = [
            Iteration(
                **{  # type: ignore[arg-type]  # ints and floats by field name, as saved
                    f: (int(v) if f in ("iteration", "qp_iterations") else float(v))
                    for f, v in zip(fields, row, strict=True)
                }
            )
            for row in hist
        ]
        acc = info.get("accuracy")
        accuracy = None if acc is None or acc_error is None else AccuracyReport.from_dict(acc, acc_error)
        return cls(
            accuracy=accuracy,
            **arrays,
            joint_names=info["joint_names"],
            coordinate_names=info["coordinate_names"],
            actuator_names=info["actuator_names"],
            output_names=info["output_names"],
            passive_names=info["passive_names"],
            passive_index=info["passive_index"],
            status=Status(info["status"]),
            iterations=info["iterations"],
            objective=info["objective"],
            history=history,
            timings=info["timings"],
            residuals=info["residuals"],
            info=run_info,
        )


def jsonable(obj: Any) -> Any:
    """``obj`` with NumPy values as Python ones, non-finite floats as ``None`` and
    statuses as their names: what ``json.dumps`` takes."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, Status):
        return obj.value
    return obj


@contextlib.contextmanager
def atomic_file(path: str | Path):
    """Yield a temporary path beside ``path`` (same suffix); when the ``with`` block
    succeeds it is renamed to ``path`` (mode 0644), otherwise removed: ``path`` is complete
    or untouched. An existing ``path`` is replaced only inside an ffplanner folder
    (:func:`ffplanner.run.runfolder.output_file`)."""
    with output_file(path) as tmp:
        yield tmp


@contextlib.contextmanager
def atomic_folder(out_dir: str | Path, overwrite: bool = True, kind: str = "run"):
    """Build a folder under a temporary name beside ``out_dir`` and rename it into place
    when the ``with`` block succeeds, so ``out_dir`` is complete or absent (or, if it
    existed, unchanged when the block fails). ``out_dir`` must be new or an ffplanner
    folder of ``kind`` (:func:`ffplanner.run.runfolder.output_folder`). Yields the temporary
    folder."""
    with output_folder(out_dir, kind, overwrite) as tmp:
        yield tmp


def write_run(result: Result, out_dir: str | Path, extras=None, overwrite: bool = True) -> Path:
    """Write the run folder ``out_dir`` atomically (:func:`atomic_folder`): ``result.npz``,
    ``summary.json``, ``history.json`` and whatever ``extras(tmp_dir, result)`` adds
    (plots, playback).

    Raises:
        OutputError: ``out_dir`` exists and is not an ffplanner run folder, or an I/O
            error, naming the path (nothing is changed).
    """
    with atomic_folder(out_dir, overwrite) as tmp:
        result.save(tmp / "result.npz")
        (tmp / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
        (tmp / "history.json").write_text(
            json.dumps([jsonable(asdict(h)) for h in result.history], indent=1) + "\n"
        )
        if extras is not None:
            extras(tmp, result)
    return Path(out_dir)
