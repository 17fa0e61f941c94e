"""What a run records besides its arrays: the grid, the scheme, the system and the files
it came from, the solver's strategies — typed, written as the flat ``summary.json`` keys
and the ``meta`` block of ``result.npz``, and read back with every field's type checked.

Results written before a field existed load with its default; unknown keys of newer
files are kept in :attr:`RunInfo.extra` and written back unchanged.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields
from importlib import metadata
from typing import Any

#: the packages whose versions every run records
PACKAGES = ("ffplanner", "pin", "proxsuite", "numpy", "scipy")

#: planes of planar machines (and ``None`` for spatial ones)
PLANES = (None, "xy", "xz", "yz")


def package_versions(extra: tuple[str, ...] = ()) -> dict[str, str]:
    """Versions of :data:`PACKAGES` and of ``extra`` (``"unknown"`` when not installed);
    a fresh dict each call."""
    return dict(_read_versions(PACKAGES + tuple(extra)))


@functools.cache
def _read_versions(names: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    # read once per process: the metadata costs about as much as a small solve
    out = {}
    for pkg in names:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return tuple(out.items())


class RunInfoError(ValueError):
    """A recorded field has the wrong type; the message names the field."""


@dataclass
class SolverRecord:
    """Which strategies the SQP ran (docs/solver.md).

    Attributes:
        termination: the test that ended the solve.
        hessian: the Hessian model of the last step (``"gauss-newton"`` or ``"exact"``).
        strategy: the Hessian strategy of the last step.
        hessian_switch_iteration: the first iteration stepped with the exact Hessian.
        switches: ``[iteration, strategy]`` each time the strategy changed.
        strategy_trials: steps computed with another strategy to compare.
        soc_steps, soc_trials: accepted and attempted second-order corrections.
        regularized_qps: QPs solved with an inertia correction; max_regularization its
            largest ``δ``.
        scaled_constraint_violation: the acceptable test's violation at the last iterate.
        damped_steps: steps taken by the damped Gauss–Newton strategy; max_damping its
            largest ``δ`` (in the Hessian's units).
    """

    termination: str = "max_iterations"
    hessian: str = "gauss-newton"
    strategy: str = "gauss-newton"
    hessian_switch_iteration: int | None = None
    switches: list[list[Any]] = field(default_factory=list)
    strategy_trials: int = 0
    soc_steps: int = 0
    soc_trials: int = 0
    regularized_qps: int = 0
    max_regularization: float = 0.0
    scaled_constraint_violation: float | None = None
    damped_steps: int = 0
    max_damping: float = 0.0


@dataclass
class RunInfo:
    """The record of one plan (units: s, rad, m; counts).

    Attributes:
        nodes: N; rho_inf: the scheme's ρ∞; h: the nominal step, h_min/h_max the grid's
            smallest and largest [s]; T: the horizon's end [s]; pre, motion, post: its
            parts [s].
        formulation: ``"minimal"`` or ``"absolute"`` coordinates; minimal_nq: nq of the
            minimal tree; body_origin: ``"com"`` when absolute body poses are at the
            centres of mass; body_coordinates: the (x, y, θ) columns of each body.
        system, problem: names; task: the task file (sweeps), overrides: its changed
            values.
        objective_regularized: J with the regularization terms; control_regularization,
            consistent_start, hessian, stabilized: the transcription's options;
            max_abs_ggl_multiplier: of the stabilized formulation.
        max_abs_u: per actuator [N or N m].
        zero_dynamics: the horizon advice at the start and end (eigenvalues, suggested
            pre- and post-actuation), as its own JSON.
        urdf, package_dirs, system_file: where the model came from; output_frames:
            output → frame; closures: loop-closure frame pairs; plane: of planar machines.
        versions: package → version.
        solver: the SQP's strategies.
        beta: the passive joints' displacement from rest per node, where nq ≠ nv.
        refinement_levels: one record per grid refinement level.
        continuation: one record per coarser solve that gave a fine grid's start (mesh
            sequencing; nodes, iterations, status, oscillates, used, solve_time_s).
        path_continuation: one record per solve of a path continuation after the SQP
            failed from the rigid guess (extent, nodes, iterations, status, solve_time_s).
        extra: keys this version does not know (kept as read).
    """

    nodes: int | None = None
    rho_inf: float | None = None
    h: float | None = None
    h_min: float | None = None
    h_max: float | None = None
    T: float | None = None
    pre: float = 0.0
    motion: float | None = None
    post: float = 0.0
    formulation: str = "minimal"
    minimal_nq: int | None = None
    body_origin: str | None = None
    body_coordinates: dict[str, list[int]] | None = None
    system: str | None = None
    problem: str | None = None
    task: str | None = None
    overrides: dict[str, Any] | None = None
    objective_regularized: float | None = None
    control_regularization: float | None = None
    consistent_start: bool | None = None
    hessian: str | None = None
    stabilized: bool | None = None
    max_abs_ggl_multiplier: float | None = None
    max_abs_u: list[float] = field(default_factory=list)
    zero_dynamics: dict[str, Any] | None = None
    urdf: str | None = None
    package_dirs: list[str] = field(default_factory=list)
    system_file: str | None = None
    output_frames: dict[str, str] = field(default_factory=dict)
    closures: list[Any] | None = None
    plane: str | None = None
    versions: dict[str, str] = field(default_factory=dict)
    solver: SolverRecord | None = None
    beta: list[list[float]] | None = None
    refinement_levels: list[dict[str, Any]] | None = None
    continuation: list[dict[str, Any]] | None = None
    path_continuation: list[dict[str, Any]] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def absolute(self) -> bool:
        """The run is in absolute (body-pose) coordinates."""
        return self.formulation == "absolute"

    def as_dict(self) -> dict[str, Any]:
        """The JSON object (``extra`` merged in; fields only some runs have are left out
        when ``None``)."""
        out: dict[str, Any] = dict(self.extra)
        for f in fields(self):
            if f.name == "extra":
                continue
            value = getattr(self, f.name)
            if f.name == "solver" and value is not None:
                value = {g.name: getattr(value, g.name) for g in fields(SolverRecord)}
            if value is not None or f.name not in _OMITTED_WHEN_NONE:
                out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Any, nodes: int | None = None, nq: int | None = None) -> RunInfo:
        """Read and type-check a recorded object; ``nodes`` and ``nq`` bound the per-node
        table and the body columns when given.

        Raises:
            RunInfoError: naming the field and what was expected.
        """
        if not isinstance(data, dict):
            raise RunInfoError("'meta' is not a mapping")
        known = {f.name for f in fields(cls)} - {"extra"}
        values: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                continue
            if value is None:
                continue
            values[key] = _CHECKS.get(key, _any)(key, value)
        if "solver" in values:
            values["solver"] = _solver(values["solver"])
        info = cls(**values, extra={k: v for k, v in data.items() if k not in known})
        _check_tables(info, nodes, nq)
        return info


#: fields that only some runs have: left out of the JSON rather than written as null
_OMITTED_WHEN_NONE = frozenset(
    {
        "body_origin",
        "body_coordinates",
        "task",
        "overrides",
        "max_abs_ggl_multiplier",
        "closures",
        "beta",
        "refinement_levels",
        "continuation",
        "path_continuation",
    }
)


def _fail(key: str, expected: str) -> RunInfoError:
    return RunInfoError(f"meta '{key}' is not {expected}")


def _any(key: str, value: Any) -> Any:
    return value


def _string(key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _fail(key, "a string")
    return value


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(key, "a finite number")
    return float(value)


def _integer(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(key, "an integer")
    return value


def _flag(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _fail(key, "true or false")
    return value


def _mapping(key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(key, "a mapping")
    return value


def _list(key: str, value: Any) -> list[Any]:
    if not isinstance(value, list):
        raise _fail(key, "a list")
    return value


def _strings(key: str, value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _fail(key, "a list of strings")
    return value


def _frames(key: str, value: Any) -> dict[str, str]:
    if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
        raise _fail(key, "a mapping of outputs to frame names")
    return value


def _plane(key: str, value: Any) -> str:
    if value not in PLANES:
        raise _fail(key, "one of xy, xz, yz or none")
    return value


def _numbers(key: str, value: Any) -> list[float]:
    if not isinstance(value, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise _fail(key, "a list of numbers")
    return [float(v) for v in value]


def _table(key: str, value: Any) -> list[list[float]]:
    if not isinstance(value, list) or not all(isinstance(row, list) for row in value):
        raise _fail(key, "a table of numbers")
    try:
        rows = [[float(v) for v in row] for row in value]
    except (TypeError, ValueError):
        raise _fail(key, "a table of numbers") from None
    if any(not math.isfinite(v) for row in rows for v in row) or len({len(r) for r in rows}) > 1:
        raise _fail(key, "a finite table with equal rows")
    return rows


def _solver(value: dict[str, Any]) -> SolverRecord:
    known = {f.name for f in fields(SolverRecord)}
    return SolverRecord(**{k: v for k, v in value.items() if k in known})


_CHECKS = {
    **dict.fromkeys(
        ["urdf", "system_file", "task", "formulation", "body_origin", "problem", "system", "hessian"],
        _string,
    ),
    **dict.fromkeys(
        [
            "rho_inf",
            "h",
            "h_min",
            "h_max",
            "T",
            "pre",
            "motion",
            "post",
            "objective_regularized",
            "control_regularization",
            "max_abs_ggl_multiplier",
        ],
        _number,
    ),
    **dict.fromkeys(["nodes", "minimal_nq"], _integer),
    **dict.fromkeys(["consistent_start", "stabilized"], _flag),
    **dict.fromkeys(["overrides", "zero_dynamics", "body_coordinates", "versions", "solver"], _mapping),
    **dict.fromkeys(["closures", "refinement_levels", "continuation", "path_continuation"], _list),
    "package_dirs": _strings,
    "output_frames": _frames,
    "plane": _plane,
    "max_abs_u": _numbers,
    "beta": _table,
}


def _check_tables(info: RunInfo, nodes: int | None, nq: int | None) -> None:
    if info.beta is not None and nodes is not None and len(info.beta) != nodes:
        raise _fail("beta", f"a ({nodes}, k) table")
    body = info.body_coordinates
    if body is not None and not all(
        isinstance(v, list)
        and len(v) == 3
        and all(isinstance(i, int) and not isinstance(i, bool) and (nq is None or 0 <= i < nq) for i in v)
        for v in body.values()
    ):
        raise _fail("body_coordinates", f"three indices in [0, {nq}) per body")
