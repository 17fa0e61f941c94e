"""The high-level entry point: build the NLP, guess, solve, package the result."""

from __future__ import annotations

import functools
import logging
import time
from importlib import metadata

import numpy as np

from . import sqp
from .errors import ConfigError
from .guess import rigid_guess
from .problem import Problem, Task
from .result import Result
from .sqp import SQPOptions
from .transcription import NLP, TranscriptionOptions, transcribe

_log = logging.getLogger(__name__)


def _versions() -> dict[str, str]:
    """Package versions for the run metadata (a fresh dict; the metadata is read once per
    process: parsing it costs about 4 ms, a third of a solve at N = 100)."""
    return dict(_read_versions())


@functools.cache
def _read_versions() -> tuple[tuple[str, str], ...]:
    out = {}
    for pkg in ("ffplanner", "pin", "proxsuite", "numpy", "scipy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return tuple(out.items())


def build(problem: Problem, options: TranscriptionOptions | None = None) -> NLP:
    """The inspectable sparse NLP of ``problem`` (see :class:`ffplanner.transcription.NLP`)."""
    return transcribe(problem, options)


def _bound_violation(nlp: NLP, x: np.ndarray) -> float:
    """Largest violation of the inequality limits (0 without limits)."""
    from .limits import violation

    rows = getattr(nlp, "inequalities", None)
    return violation(rows, x) if rows is not None else 0.0


def make_result(nlp: NLP, res: sqp.SQPResult, setup_time: float) -> Result:
    """Package an SQP result with residual checks computed from the final iterate."""
    if getattr(nlp, "inequalities", None) is not None and nlp.n_in:
        from .limits import worst_bound

        worst = worst_bound(nlp.inequalities, res.x, nlp.t)
        if worst is not None:
            _log.warning("status %s: %s", res.status.value, worst)
    sys = nlp.system
    z = nlp.split(res.x)
    c = nlp.constraints(res.x)
    y = np.array([sys.output(q) for q in z["q"]])
    servo = np.abs(y - nlp.y_des)
    residuals = {
        "max_servo_error": float(servo.max()),
        "max_dynamics_residual": float(np.abs(c[nlp.row["dyn"]]).max()),
        "max_integration_residual": float(np.abs(c[nlp.row["ga"]]).max()),
        **({"max_servo_velocity_error": float(np.abs(c[nlp.row["servo_v"]]).max())}
           if "servo_v" in nlp.row else {}),
        "max_constraint_violation": float(np.abs(c).max()),
        "stationarity": float(res.stationarity),
        "max_bound_violation": _bound_violation(nlp, res.x),
    }
    for o in sys.outputs:
        residuals[f"max_servo_error_{o.name}"] = float(servo[:, sys.output_slice(o.name)].max())
    s = nlp.options.scheme
    meta = {"nodes": nlp.N, "rho_inf": s.rho_inf, "h": nlp.h, "T": float(nlp.t[-1]),
            "pre": nlp.horizon.pre, "motion": nlp.horizon.motion, "post": nlp.horizon.post,
            "formulation": "absolute" if hasattr(sys, "minimal") else "minimal",
            "minimal_nq": sys.minimal.nq if hasattr(sys, "minimal") else sys.nq,
            # absolute coordinates: body (x, y) are centres of mass (the viewer needs it)
            **({"body_origin": "com"} if hasattr(sys, "minimal") else {}),
            "system": sys.name, "problem": nlp.problem.name,
            "objective_regularized": nlp.objective(res.x, regularized=True),
            "control_regularization": nlp.options.control_regularization,
            "consistent_start": nlp.options.consistent_start, "hessian": nlp.options.hessian,
            "stabilized": nlp.options.stabilized,
            **({"max_abs_ggl_multiplier": float(np.abs(z["nu"]).max(initial=0.0))}
               if nlp.options.stabilized else {}),
            "max_abs_u": np.abs(z["u"]).max(axis=0).tolist(),
            "zero_dynamics": (nlp.horizon_advice.as_dict()
                              if getattr(nlp, "horizon_advice", None) is not None else None),
            "urdf": sys.urdf, "package_dirs": list(sys.package_dirs),
            "system_file": None if sys.source is None else str(sys.source),
            "output_frames": {o.name: o.frame for o in sys.outputs}, "plane": sys.plane,
            "versions": _versions()}
    timings = {"solve_time_s": res.solve_time_s, "setup_time_s": setup_time,
               "qp_time_s": res.qp_time_s, "eval_time_s": res.eval_time_s}
    # "β": the elastic passive joints (spring or damper); on closed loops the other passive
    # joints (prismatic legs, plate revolutes) are just kinematics
    beta = [(p, i) for p, i in zip(sys.passive, sys.passive_v, strict=True)
            if p.stiffness > 0 or p.damping > 0] or list(zip(sys.passive, sys.passive_v, strict=True))
    if not sys.is_euclidean:  # β on the manifold: the tangent displacement from rest
        disp = np.array([sys.elastic_displacement(q) for q in z["q"]])
        meta["beta"] = disp[:, [int(i) for _, i in beta]].tolist()
    return Result(t=nlp.t.copy(), q=z["q"].copy(), v=z["v"].copy(), qdd=z["qdd"].copy(),
                  a=z["a"].copy(), lam=z["lam"].copy(), u=z["u"].copy(), y=y,
                  y_des=nlp.y_des.copy(), joint_names=sys.joint_names,
                  coordinate_names=sys.coordinate_names, actuator_names=list(sys.actuated),
                  output_names=sys.output_labels(), passive_names=[p.name for p, _ in beta],
                  passive_index=[int(i) for _, i in beta], status=res.status,
                  iterations=res.iterations, objective=nlp.objective(res.x, regularized=False),
                  history=res.history, timings=timings, residuals=residuals, meta=meta)


def formulate(problem: Problem, formulation: str = "minimal") -> Problem:
    """``problem`` in the given formulation: ``"minimal"`` (as loaded) or ``"absolute"``
    (:class:`ffplanner.absolute.AbsoluteSystem` generated from the same URDF)."""
    if formulation == "minimal":
        return problem
    if formulation == "absolute":
        from dataclasses import replace

        from .absolute import AbsoluteSystem

        return replace(problem, system=AbsoluteSystem(problem.system))
    raise ConfigError(f"got {formulation!r}", field="formulation", expected="minimal or absolute")


def plan(problem: Problem | Task, options: TranscriptionOptions | None = None,
         solver: SQPOptions | None = None, callback=None) -> Result:
    """Plan the feed-forward for ``problem`` (or a loaded :class:`Task`).

    Returns a :class:`Result` whatever the outcome; check ``result.converged``.

    Raises:
        UnreachablePathError: the initial guess finds the path out of reach.
    """
    if isinstance(problem, Task):
        options = options or problem.transcription
        solver = solver or problem.solver
        problem = formulate(problem.problem, problem.formulation)
    t0 = time.perf_counter()
    nlp = build(problem, options)
    x0 = rigid_guess(nlp, problem.seed)
    if getattr(nlp.system, "nlam", 0) == 0:  # pre/post-actuation long enough? (warns)
        from .zero_dynamics import check_horizon

        nlp.horizon_advice = check_horizon(nlp, x0)
    setup = time.perf_counter() - t0
    _log.info("NLP: %d variables, %d equality rows, %d inequality rows; setup %.3f s",
              nlp.n, nlp.n_eq, nlp.n_in, setup)
    res = sqp.solve(nlp, x0, solver, callback=callback)
    return make_result(nlp, res, setup)
