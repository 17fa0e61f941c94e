"""A solve packaged as a :class:`~ffplanner.run.result.Result`: the plan's arrays, the
residual checks recomputed from the final iterate, the timings and the run's record
(:class:`~ffplanner.run.run_info.RunInfo`)."""

from __future__ import annotations

import logging

import numpy as np

from ffplanner.model.absolute import AbsoluteSystem
from ffplanner.problem.limits import violation
from ffplanner.run.result import Result
from ffplanner.run.run_info import RunInfo, SolverRecord, package_versions
from ffplanner.solvers import sqp
from ffplanner.transcription.nlp import NLP

_log = logging.getLogger("ffplanner.planner")


def make_result(nlp: NLP, res: sqp.SQPResult, setup_time: float) -> Result:
    """Package an SQP result with residual checks computed from the final iterate."""
    if nlp.n_in:
        from ffplanner.problem.limits import worst_bound

        worst = worst_bound(nlp.inequalities, res.x, nlp.t)
        if worst is not None:
            _log.warning("status %s: %s", res.status.value, worst)
    system = nlp.system
    z = nlp.split(res.x)
    # one evaluation (own buffers) gives the residuals and the outputs y(q_k) of all nodes
    data = nlp.create_data()
    c = nlp.evaluate(res.x, jacobian=False, data=data)[0]
    y = data.Y.copy()
    servo = np.abs(y - nlp.y_des)
    residuals = {
        "max_servo_error": float(servo.max()),
        "max_dynamics_residual": float(np.abs(c[nlp.row["dyn"]]).max()),
        "max_integration_residual": float(np.abs(c[nlp.row["ga"]]).max()),
        **(
            {"max_servo_velocity_error": float(np.abs(c[nlp.row["servo_v"]]).max())}
            if "servo_v" in nlp.row
            else {}
        ),
        "max_constraint_violation": float(np.abs(c).max()),
        "stationarity": float(res.stationarity),
        "max_bound_violation": violation(nlp.inequalities, res.x),  # 0 without limits
    }
    for o in system.outputs:
        residuals[f"max_servo_error_{o.name}"] = float(servo[:, system.output_slice(o.name)].max())
    s = nlp.options.scheme
    absolute = isinstance(system, AbsoluteSystem)
    info = RunInfo(
        nodes=nlp.N,
        rho_inf=s.rho_inf,
        h=nlp.h,
        h_min=float(nlp.hk.min()),
        h_max=float(nlp.hk.max()),
        T=float(nlp.t[-1]),
        pre=nlp.horizon.pre,
        motion=nlp.horizon.motion,
        post=nlp.horizon.post,
        formulation="absolute" if absolute else "minimal",
        minimal_nq=system.minimal.nq if absolute else system.nq,
        # absolute coordinates: body (x, y) are centres of mass (the viewer needs it)
        body_origin="com" if absolute else None,
        system=system.name,
        problem=nlp.problem.name,
        objective_regularized=nlp.objective(res.x, regularized=True),
        control_regularization=nlp.options.control_regularization,
        consistent_start=nlp.options.consistent_start,
        hessian=nlp.options.hessian,
        stabilized=nlp.options.stabilized,
        max_abs_ggl_multiplier=(float(np.abs(z["ggl"]).max(initial=0.0)) if nlp.options.stabilized else None),
        max_abs_u=np.abs(z["u"]).max(axis=0).tolist(),
        zero_dynamics=(nlp.horizon_advice.as_dict() if nlp.horizon_advice is not None else None),
        urdf=system.urdf,
        package_dirs=list(system.package_dirs),
        system_file=None if system.source is None else str(system.source),
        output_frames={o.name: o.frame for o in system.outputs},
        plane=system.plane,
        versions=package_versions(),
        # which strategies the SQP ran (its termination test, Hessian switches, ...)
        solver=SolverRecord(
            termination=res.termination,
            hessian=res.hessian,
            strategy=res.strategy,
            hessian_switch_iteration=res.hessian_switch_iteration,
            switches=[list(sw) for sw in res.switches],
            strategy_trials=res.strategy_trials,
            soc_steps=res.soc_steps,
            soc_trials=res.soc_trials,
            regularized_qps=res.regularized_qps,
            max_regularization=res.max_regularization,
            damped_steps=res.damped_steps,
            max_damping=res.max_damping,
            scaled_constraint_violation=(
                res.scaled_constraint_violation if np.isfinite(res.scaled_constraint_violation) else None
            ),
        ),
    )
    timings = {
        "solve_time_s": res.solve_time_s,
        "setup_time_s": setup_time,
        "qp_time_s": res.qp_time_s,
        "eval_time_s": res.eval_time_s,
    }
    # "β": the elastic passive joints (spring or damper); on closed loops the other passive
    # joints (prismatic legs, plate revolutes) are just kinematics
    beta = [
        (p, i)
        for p, i in zip(system.passive, system.passive_v, strict=True)
        if p.stiffness > 0 or p.damping > 0
    ] or list(zip(system.passive, system.passive_v, strict=True))
    if not system.is_euclidean:  # β on the manifold: the tangent displacement from rest
        disp = np.array([system.elastic_displacement(q) for q in z["q"]])
        info.beta = disp[:, [int(i) for _, i in beta]].tolist()
    return Result(
        t=nlp.t.copy(),
        q=z["q"].copy(),
        v=z["v"].copy(),
        qdd=z["qdd"].copy(),
        a=z["a"].copy(),
        lam=z["lam"].copy(),
        u=z["u"].copy(),
        y=y,
        y_des=nlp.y_des.copy(),
        joint_names=system.joint_names,
        coordinate_names=system.coordinate_names,
        actuator_names=list(system.actuated),
        output_names=system.output_labels(),
        passive_names=[p.name for p, _ in beta],
        passive_index=[int(i) for _, i in beta],
        status=res.status,
        iterations=res.iterations,
        objective=nlp.objective(res.x, regularized=False),
        history=res.history,
        timings=timings,
        residuals=residuals,
        info=info,
    )
