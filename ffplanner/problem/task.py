"""The *what*: a system, the prescribed output paths over a horizon, and the objective.

:func:`load_task` reads ``task.yaml`` into a :class:`Task`, which bundles the
:class:`Problem` with the transcription and solver options the file asks for.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path as FsPath

import numpy as np

from ffplanner.analysis.accuracy import AccuracyOptions
from ffplanner.config import Section, check_vector, load_yaml
from ffplanner.errors import ConfigError, UnknownNameError
from ffplanner.model.absolute import AbsoluteSystem
from ffplanner.model.system import System
from ffplanner.problem.limits import Limits, Rest, parse_limits, parse_rest
from ffplanner.problem.objectives import OBJECTIVES, ControlEffort, Objective, PassiveMotion, Posture
from ffplanner.problem.paths import (
    PATH_TYPES,
    Arc,
    Arc3,
    Hold,
    Horizon,
    Line,
    Reference,
    Samples,
    Spline,
    time_law,
)
from ffplanner.solvers.qp import BACKENDS
from ffplanner.solvers.sqp import SQPOptions
from ffplanner.transcription.nlp import TranscriptionOptions
from ffplanner.transcription.scheme import GeneralizedAlpha

FORMULATIONS = ("minimal", "absolute")


@dataclass
class Problem:
    """A feed-forward planning problem.

    Attributes:
        system: the multibody system.
        reference: desired outputs ``y_d(t)`` over the horizon.
        objectives: terms of ``J``.
        seed: joint values [rad or m] near the wanted inverse-kinematics branch at the
            start (unlisted joints at rest/neutral).
        name: a label.
        limits: actuator-effort, joint-position and joint-velocity bounds (inequality
            rows of the NLP, see :mod:`ffplanner.problem.limits`).
        rest: optional rest boundary conditions (zero velocities at the start/end).
    """

    system: System | AbsoluteSystem
    reference: Reference
    objectives: list[Objective] = field(default_factory=lambda: [PassiveMotion()])
    seed: dict[str, float] = field(default_factory=dict)
    name: str = "problem"
    limits: Limits = field(default_factory=Limits)
    rest: Rest = field(default_factory=Rest)

    def with_nodes(self, nodes: int) -> Problem:
        """The same problem on a uniform grid of ``nodes`` nodes."""
        hz = replace(self.reference.horizon, nodes=nodes, grid=None)
        return replace(self, reference=self.reference.with_horizon(hz))

    def with_grid(self, times: np.ndarray) -> Problem:
        """The same problem on the node times ``times`` [s] (0 … T, strictly increasing)."""
        return replace(self, reference=self.reference.with_horizon(self.reference.horizon.with_grid(times)))

    def with_extent(self, extent: float) -> Problem:
        """The same problem with ``extent`` (0 < extent ≤ 1) of its paths' travel
        (:class:`~ffplanner.problem.paths.Reference`)."""
        return replace(self, reference=self.reference.with_extent(extent))


@dataclass
class Task:
    """A task file's content: the problem and how to transcribe and solve it."""

    problem: Problem
    transcription: TranscriptionOptions
    solver: SQPOptions
    formulation: str = "minimal"
    source: str | None = None
    accuracy: AccuracyOptions = field(default_factory=AccuracyOptions)

    def override(
        self,
        *,
        nodes: int | None = None,
        rho_inf: float | None = None,
        formulation: str | None = None,
        stabilized: bool | None = None,
        tol: float | None = None,
        rel_tol: float | None = None,
    ) -> Task:
        """A copy with the command-line overrides applied (validated); ``tol`` is the
        accuracy tolerance [each output's unit] (0: keep the given grid), ``rel_tol`` the
        fraction of a position path's extent the refinement aims at [-] (0: off)."""
        task = self
        if tol is not None:
            try:
                task = replace(task, accuracy=replace(task.accuracy, tolerance=tol))
            except ConfigError as exc:
                raise exc.relabel("--tol") from None
        if rel_tol is not None:
            try:
                task = replace(task, accuracy=replace(task.accuracy, relative=rel_tol))
            except ConfigError as exc:
                raise exc.relabel("--rel-tol") from None
        if nodes is not None:
            try:
                problem = task.problem.with_nodes(nodes)
            except ConfigError as exc:
                raise exc.relabel("--nodes") from None
            check_memory(task.problem.system, nodes, formulation or task.formulation, field="--nodes")
            task = replace(task, problem=problem)
        if rho_inf is not None:
            try:
                scheme = GeneralizedAlpha(rho_inf)
            except ConfigError as exc:
                raise exc.relabel("--rho-inf") from None
            task = replace(task, transcription=replace(task.transcription, scheme=scheme))
        if stabilized is not None:
            task = replace(task, transcription=replace(task.transcription, stabilized=bool(stabilized)))
        if formulation is not None:
            if formulation not in FORMULATIONS:
                raise ConfigError(
                    f"got {formulation!r}",
                    field="--formulation",
                    expected="one of " + ", ".join(FORMULATIONS),
                )
            task = replace(task, formulation=formulation)
        return task


def _parse_path(sec: Section, dim: int, base: FsPath | None = None):
    kind = sec.string("type", choices=list(PATH_TYPES))
    if kind == "spline":
        sec.check_keys(["type", "points", "bc"])
        raw = sec.raw("points")
        if isinstance(raw, (str, bytes)) or not isinstance(raw, list) or len(raw) < 2:
            raise sec.error("points", f"got {raw!r}", expected="a list of at least 2 points")
        pts = [check_vector(p, sec.file, sec.field(f"points[{i}]"), size=dim) for i, p in enumerate(raw)]
        bc = sec.string("bc", "natural", choices=["natural", "not-a-knot"])
        try:
            return Spline(pts, bc=bc)
        except ConfigError as exc:
            raise sec.error("points", exc.message, expected=exc.expected) from None
    if kind == "csv":
        sec.check_keys(["type", "file", "timing"])
        f = (base or FsPath(".")) / sec.string("file")
        timing = sec.string("timing", "law", choices=["law", "time"])
        _check_csv(f, sec)
        samples = Samples.from_csv(f, timing)
        if samples.dim != dim:
            raise sec.error(
                "file",
                f"{f} has {samples.dim} value column(s)",
                expected=f"{dim} (one per output component) after the t column",
            )
        return samples
    if kind == "line":
        sec.check_keys(["type", "start", "end"])
        return Line(tuple(sec.vector("start", size=dim)), tuple(sec.vector("end", size=dim)))
    if kind == "hold":
        sec.check_keys(["type", "point"])
        return Hold(tuple(sec.vector("point", size=dim)))
    sec.check_keys(["type", "center", "radius", "start_angle", "end_angle", "axes"])
    if "axes" in sec or dim != 2:
        if dim < 2 or "axes" not in sec:
            raise sec.error(
                "type",
                f"an arc in {dim} dimension(s) needs 'axes'",
                expected="a 2-component output, or 'axes: [e1, e2]' spanning the arc's plane",
            )
        raw = sec.raw("axes")
        if not isinstance(raw, list) or len(raw) != 2:
            raise sec.error("axes", f"got {raw!r}", expected="two vectors [e1, e2]")
        e1, e2 = (check_vector(a, sec.file, sec.field(f"axes[{i}]"), size=dim) for i, a in enumerate(raw))
        a1, a2 = np.asarray(e1), np.asarray(e2)
        if np.linalg.norm(
            np.cross(a1, a2) if dim == 3 else a2 - (a2 @ a1) / max(a1 @ a1, 1e-300) * a1
        ) <= 1e-9 * max(1e-300, float(np.linalg.norm(a1) * np.linalg.norm(a2))):
            raise sec.error("axes", "the two axes are parallel or zero", expected="two independent vectors")
        return Arc3(
            tuple(sec.vector("center", size=dim)),
            sec.number("radius", low=0.0, low_open=True),
            sec.number("start_angle"),
            sec.number("end_angle"),
            (tuple(e1), tuple(e2)),
        )
    cx, cy = sec.vector("center", size=2)
    return Arc(
        (cx, cy),
        sec.number("radius", low=0.0, low_open=True),
        sec.number("start_angle"),
        sec.number("end_angle"),
    )


#: largest CSV path file read [bytes]
MAX_CSV_BYTES = 16 << 20


def _check_csv(path: FsPath, sec: Section) -> None:
    """A CSV path file is a text file of bounded size whose numbers are finite and within
    :data:`~ffplanner.config.MAX_MAGNITUDE` (binary bytes, ``nan`` or ``1e400`` would
    otherwise surface later as a traceback or a NaN trajectory)."""
    from ffplanner.config import MAX_MAGNITUDE

    if not path.is_file():
        return  # Samples.from_csv says so
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_CSV_BYTES + 1)
    except OSError as exc:
        raise sec.error("file", f"cannot read {path}: {exc.strerror or exc}") from None
    if len(raw) > MAX_CSV_BYTES:
        raise sec.error(
            "file", f"{path} is larger than {MAX_CSV_BYTES} bytes", expected="a CSV file of samples"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise sec.error(
            "file", f"{path} is not UTF-8 text (byte {exc.start})", expected="a CSV file of samples"
        ) from None
    for i, line in enumerate(text.splitlines()):
        for x in line.split(","):
            try:
                v = float(x)
            except ValueError:
                continue
            if not abs(v) <= MAX_MAGNITUDE:
                raise sec.error(
                    "file",
                    f"{path} line {i + 1}: got {x.strip()[:40]!r}",
                    expected=f"finite numbers of magnitude at most {MAX_MAGNITUDE:g}",
                )


def _parse_objective(sec: Section, seed: dict[str, float], system: System) -> Objective:
    kind = sec.string("type", choices=list(OBJECTIVES))
    if kind == "posture":
        sec.check_keys(["type", "joints", "weight", "reference"])
        joints = tuple(sec.strings("joints")) if "joints" in sec else None
        reference = None
        if sec.raw("reference", None) == "seed":  # the initial guess's branch
            chosen = system.actuated if joints is None else joints
            reference = tuple((j, v) for j, v in seed.items() if j in chosen)
        elif "reference" in sec:
            ref = sec.section("reference")
            reference = tuple((j, ref.number(j)) for j in ref.keys())
        return Posture(joints, sec.number("weight", Posture.weight, low=0.0), reference)
    if kind == "passive_motion":
        sec.check_keys(["type", "joints", "weight"])
        joints = tuple(sec.strings("joints")) if "joints" in sec else None
        return PassiveMotion(joints, sec.number("weight", 1.0, low=0.0))
    sec.check_keys(["type", "weight", "per_actuator"])
    per = tuple(sec.vector("per_actuator")) if "per_actuator" in sec else None
    return ControlEffort(sec.number("weight", 1.0, low=0.0), per)


def load_task(path: str | FsPath, system: System | None = None) -> Task:
    """Read ``task.yaml``: the system file it names, horizon, paths, time law, objective,
    scheme, regularization, initial-guess seed and solver options.

    Raises:
        ConfigError: with the file and field at fault.
    """
    path = FsPath(path)
    sec = Section(load_yaml(path), path)
    sec.check_keys(
        [
            "name",
            "system",
            "horizon",
            "time_law",
            "paths",
            "objective",
            "scheme",
            "formulation",
            "regularization",
            "initial_guess",
            "solver",
            "limits",
            "rest",
            "accuracy",
        ]
    )
    if system is None:
        sys_file = (path.parent / sec.string("system")).resolve()
        system = System.from_file(sys_file)
    hsec = sec.section("horizon")
    hsec.check_keys(["pre", "motion", "post", "nodes"])
    try:
        # motion >= 1 us: a shorter one makes 1/h^2 overflow (the check says so, not an SVD)
        horizon = Horizon(
            hsec.number("pre", 0.0),
            hsec.number("motion", low=1e-6),
            hsec.number("post", 0.0),
            int(hsec.number("nodes", integer=True)),
        )  # Horizon checks the ranges; the error gets the file here
    except ConfigError as exc:
        raise (exc.relabel(exc.field, file=path) if exc.file is None else exc) from None
    try:
        law = time_law(sec.string("time_law", "quintic"))
    except ConfigError as exc:
        raise sec.error("time_law", str(exc)) from None
    psec = sec.section("paths")
    for name in psec.keys():
        if name not in system.output_names:
            raise UnknownNameError("output", name, system.output_names, file=path, field=f"paths.{name}")
    paths = []
    for out in system.outputs:
        if out.name not in psec:
            raise psec.error(
                out.name,
                "no path for this output",
                expected=f"a path for each output ({', '.join(system.output_names)})",
            )
        paths.append(_parse_path(psec.section(out.name), out.size, path.parent))
    gsec = sec.section("initial_guess", {})
    gsec.check_keys(["seed"])
    seed_sec = gsec.section("seed", {})
    seed = {}
    for j in seed_sec.keys():
        if j not in system.joint_names:
            raise UnknownNameError("joint", j, system.joint_names, file=path, field=f"initial_guess.seed.{j}")
        seed[j] = seed_sec.number(j)
    objectives: list[Objective] = []
    raw_obj = sec.raw("objective", [{"type": "passive_motion"}])
    if not isinstance(raw_obj, list) or not raw_obj:
        raise sec.error("objective", f"got {raw_obj!r}", expected="a non-empty list of terms")
    for i, item in enumerate(raw_obj):
        obj = _parse_objective(Section(item, path, f"objective[{i}]"), seed, system)
        try:
            obj.weights(system)
        except ConfigError as exc:
            raise ConfigError(
                exc.message, file=path, field=f"objective[{i}]", expected=exc.expected
            ) from None
        objectives.append(obj)
    ssec = sec.section("scheme", {})
    ssec.check_keys(["type", "rho_inf", "stabilized"])
    ssec.string("type", "generalized-alpha", choices=["generalized-alpha"])
    scheme = GeneralizedAlpha(ssec.number("rho_inf", 0.5, low=0.0, high=1.0))
    rsec = sec.section("regularization", {})
    rsec.check_keys(["control", "acceleration", "multipliers", "consistent_start"])
    solver_sec = sec.section("solver", {})
    solver_sec.check_keys(
        [
            "max_iterations",
            "max_time_s",
            "tol_constraint",
            "tol_stationarity",
            "hessian",
            "convexify",
            "qp_eps_abs",
            "line_search",
            "qp_backend",
        ]
    )
    try:
        transcription = TranscriptionOptions(
            scheme=scheme,
            consistent_start=rsec.boolean("consistent_start", True),
            control_regularization=rsec.number("control", 1e-8, low=0.0),
            acceleration_regularization=rsec.number("acceleration", 1e-8, low=0.0),
            multiplier_regularization=rsec.number("multipliers", 1e-6, low=0.0),
            hessian=solver_sec.string("hessian", "gauss-newton", choices=["exact", "gauss-newton"]),
            convexify=solver_sec.boolean("convexify", False),
            stabilized=ssec.boolean("stabilized", False),
        )
    except ConfigError as exc:  # checks across fields: the options know no file
        if exc.file:
            raise
        raise ConfigError(exc.message, file=path, field=exc.field, expected=exc.expected) from None
    solver = SQPOptions(
        max_iterations=int(solver_sec.number("max_iterations", 50, integer=True, low=1)),
        max_time_s=(
            solver_sec.number("max_time_s", low=0.0, low_open=True)
            if "max_time_s" in solver_sec
            else float("inf")
        ),
        tol_constraint=solver_sec.number("tol_constraint", 1e-10, low=0.0, low_open=True),
        tol_stationarity=solver_sec.number("tol_stationarity", 1e-7, low=0.0, low_open=True),
        qp_eps_abs=solver_sec.number("qp_eps_abs", 1e-9, low=0.0, low_open=True),
        line_search=solver_sec.boolean("line_search", True),
        qp_backend=solver_sec.string("qp_backend", "auto", choices=list(BACKENDS)),
    )
    formulation = sec.string("formulation", "minimal", choices=list(FORMULATIONS))
    limits = parse_limits(sec.section("limits"), system) if "limits" in sec else Limits()
    rest = parse_rest(sec.raw("rest"), path) if "rest" in sec else Rest()
    check_memory(system, horizon.nodes, formulation, file=path, field="horizon.nodes")
    problem = Problem(
        system,
        Reference(paths, law, horizon),
        objectives,
        seed,
        name=sec.string("name", path.stem),
        limits=limits,
        rest=rest,
    )
    return Task(
        problem,
        transcription,
        solver,
        formulation,
        source=str(path),
        accuracy=_parse_accuracy(sec.section("accuracy", {})),
    )


def _parse_accuracy(sec: Section) -> AccuracyOptions:
    """``accuracy: {tolerance, relative, max_nodes, max_levels, max_time_s, zigzag_limit,
    refinement}``."""
    sec.check_keys(
        ["tolerance", "relative", "max_nodes", "max_levels", "max_time_s", "zigzag_limit", "refinement"]
    )
    d = AccuracyOptions()
    try:
        return AccuracyOptions(
            tolerance=sec.number("tolerance", d.tolerance, low=0.0),
            relative=sec.number("relative", d.relative, low=0.0),
            max_nodes=int(sec.number("max_nodes", d.max_nodes, integer=True, low=3)),
            max_levels=int(sec.number("max_levels", d.max_levels, integer=True, low=1)),
            max_time_s=sec.number("max_time_s", d.max_time_s, low=0.0, low_open=True),
            zigzag_limit=sec.number("zigzag_limit", d.zigzag_limit, low=0.0, low_open=True),
            refinement=sec.string("refinement", d.refinement),
        )
    except ConfigError as exc:
        if exc.file:
            raise
        raise ConfigError(exc.message, file=sec.file, field=exc.field, expected=exc.expected) from None


#: bytes of memory per node and per squared variable count of a node, the peak measured
#: while planning the serial and UR5 tasks (docs/security.md), rounded up
BYTES_PER_NODE_VARIABLE2 = 120


def memory_estimate(system: System | AbsoluteSystem, nodes: int, formulation: str = "minimal") -> int:
    """Estimated peak memory [bytes] of planning ``system`` on ``nodes`` nodes: the NLP's
    sparse Jacobian and Hessian and the QP factors grow as nodes x (variables per node)^2.
    The absolute formulation adds a planar pose (3 coordinates) per body."""
    per_node = system.nq + 3 * system.nv + system.nu + system.nlam
    if formulation == "absolute":
        per_node += 4 * 3 * (system.model.nbodies - 1) + 2 * system.model.njoints
    return int(BYTES_PER_NODE_VARIABLE2 * int(nodes) * per_node**2)


def memory_limit() -> int:
    """Half of this machine's physical memory [bytes]: the most one plan may ask for."""
    import os

    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError):  # no sysconf: assume a small machine
        return 4 << 30


def check_memory(
    system: System | AbsoluteSystem,
    nodes: int,
    formulation: str = "minimal",
    *,
    file=None,
    field: str = "horizon.nodes",
) -> None:
    """Refuse a grid whose :func:`memory_estimate` exceeds :func:`memory_limit` before
    anything is allocated.

    Raises:
        ConfigError: naming the estimate, the limit and the largest node count that fits.
    """
    need, limit = memory_estimate(system, nodes, formulation), memory_limit()
    if need <= limit:
        return
    fits = max(3, nodes * limit // need)
    raise ConfigError(
        f"{nodes} nodes would need about {need / 2**30:.3g} GiB of memory for "
        f"this system ({formulation} formulation), more than the limit of "
        f"{limit / 2**30:.3g} GiB (half of this machine's memory)",
        file=file,
        field=field,
        expected=f"at most about {fits} nodes",
    )
