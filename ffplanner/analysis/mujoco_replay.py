"""Replay of a planned feed-forward in MuJoCo: dynamics nobody here wrote.

The system's URDF is compiled by MuJoCo's own URDF importer (visuals and collisions
stripped, so meshes are never read; the inertials are kept as they are:
``inertiafromgeom="false"``, static bodies not fused). Everything ffplanner adds to
the URDF is set on MuJoCo's side of the model:

- the passive joints' springs and dampers as joint ``stiffness`` and ``damping``, with
  ``springref`` at the rest angle (MuJoCo's spring force is
  ``−stiffness (q − springref)``); no armature, friction loss, joint limits or the
  actuator force clamp MuJoCo makes of a URDF effort limit;
- the actuated joints as ``motor`` actuators (gain 1: ``ctrl`` is the force [N] or
  torque [N m]) driven by the planned ``u``, piecewise linear in time like the
  project's replay, evaluated at the middle of every fine step so that the zero-order
  hold of ``ctrl`` over a step keeps the linear interpolant's second-order accuracy;
- the system's gravity; contacts off;
- loop closures as ``connect`` (point) or ``weld`` equality constraints between sites
  at the closure frames, with a stiff reference time constant.

Integration is MuJoCo's fourth-order Runge–Kutta (``RK4``) with a fixed fine step
(default 1e-4 s, adjusted per grid interval so that every node and sample time is hit
exactly). The outputs are computed from MuJoCo's ``qpos`` by Pinocchio's forward
kinematics: the dynamics stay MuJoCo's, and the output frames need no MuJoCo sites.
Optional PD feedback on the actuated joints, ``u = u_ff + kp (q_p − q) + kd (v_p − v)``
with the planned ``(q_p, v_p)`` (cubic Hermite between nodes), as in
:mod:`ffplanner.analysis.replay`. Measured agreement with the project's replay:
docs/verification.md.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ffplanner.analysis.refine import hermite
from ffplanner.analysis.replay_files import ReplayTrace, check_gains, deviation_stats, gains
from ffplanner.errors import ConfigError, FFPlannerError, ModelError

if TYPE_CHECKING:
    from ffplanner.model.system import System
    from ffplanner.run.result import Result

__all__ = ["MujocoOptions", "MujocoReplay", "compile_model", "mujoco_replay"]

#: equality constraints' reference time constant, in fine steps (MuJoCo needs >= 2)
_EQ_TIMECONST_STEPS = 10


@dataclass(frozen=True)
class MujocoOptions:
    """How to replay in MuJoCo.

    Attributes:
        timestep: the largest fine step [s] (RK4); each grid interval uses the largest
            step ≤ this that divides it into a whole number of steps per sample.
        integrator: ``"RK4"`` (explicit, fourth order) or ``"implicitfast"``.
        kp, kd: PD gains on the actuated joints [N/m, N m/rad; N s/m, N m s/rad], scalar
            or one per actuator.
        feedforward: apply the planned ``u`` (``False``: feedback alone).
        samples_per_interval: output samples per grid interval (> 1 needs the reference).
    """

    timestep: float = 1e-4
    integrator: str = "RK4"
    kp: float | tuple[float, ...] = 0.0
    kd: float | tuple[float, ...] = 0.0
    feedforward: bool = True
    samples_per_interval: int = 1

    def __post_init__(self) -> None:
        ts = self.timestep
        if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not 1e-7 <= ts <= 1e-2:
            raise ConfigError(f"got {ts!r}", field="timestep", expected="a step in [1e-7, 1e-2] s")
        if self.integrator not in ("RK4", "implicitfast"):
            raise ConfigError(f"got {self.integrator!r}", field="integrator", expected="RK4 or implicitfast")
        check_gains(self.kp, self.kd)
        s = self.samples_per_interval
        if isinstance(s, bool) or int(s) != s or s < 1:
            raise ConfigError(f"got {s!r}", field="samples_per_interval", expected="an integer >= 1")

    @property
    def has_pd(self) -> bool:
        return bool(np.any(np.asarray(self.kp) > 0) or np.any(np.asarray(self.kd) > 0))


@dataclass
class MujocoReplay(ReplayTrace):
    """A MuJoCo replay (:class:`~ffplanner.analysis.replay_files.ReplayTrace`, Pinocchio
    configurations from MuJoCo's joint positions, plus the options it ran with)."""

    options: MujocoOptions = field(default_factory=MujocoOptions)

    def summary(self) -> dict[str, Any]:
        """JSON-able summary in the structure of ``replay.json``."""
        import mujoco

        o = self.options
        return {
            "options": {
                "engine": "mujoco",
                "mujoco_version": mujoco.__version__,
                "integrator": o.integrator,
                "timestep_s": o.timestep,
                "kp": np.atleast_1d(o.kp).tolist(),
                "kd": np.atleast_1d(o.kd).tolist(),
                "feedforward": o.feedforward,
                "samples_per_interval": o.samples_per_interval,
                "interpolation": "piecewise linear u between nodes, at mid-step",
            },
            **self.stats,
            "series": {
                "t": self.t.tolist(),
                "error": {lab: self.error[:, i].tolist() for i, lab in enumerate(self.output_labels)},
            },
        }


# ----------------------------------------------------------------- the model
def _urdf_without_geometry(urdf: str | Path) -> str:
    """The URDF text with visuals and collisions removed and MuJoCo's compiler options."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"cannot read the URDF for MuJoCo: {exc}", file=urdf) from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        discardvisual="true",
        inertiafromgeom="false",
        fusestatic="false",
        balanceinertia="false",
        autolimits="true",
    )
    return ET.tostring(root, encoding="unicode")


def compile_model(
    system: System,
    timestep: float = 1e-4,
    integrator: str = "RK4",
    kp: np.ndarray | None = None,
    kd: np.ndarray | None = None,
):
    """MuJoCo's model of ``system``: ``(mjModel, joint names in MuJoCo order)``.

    ``kp``, ``kd`` (one per actuator) make each motor an affine actuator, force
    ``ctrl − kp q − kd q̇``, so that PD feedback is part of MuJoCo's dynamics (evaluated
    at every Runge–Kutta stage: the last joints of an arm have inertias so small that a
    feedback held over a step would be unstable).

    Raises:
        ConfigError: a floating base or a joint MuJoCo's URDF importer maps differently.
        ModelError: MuJoCo cannot compile the URDF.
    """
    import mujoco

    if system.model.joints[1].nq != 1 and system.model.joints[1].nv > 1:
        raise ConfigError(
            f"system {system.name}: a floating base is not replayed in MuJoCo "
            "(its URDF importer adds no base joint)",
            field="base",
            expected="a fixed base",
        )
    if system.urdf is None:
        raise ModelError(
            f"system '{system.name}' has no URDF file for MuJoCo to compile "
            "(expected a system loaded from a URDF)"
        )
    try:
        spec = mujoco.MjSpec.from_string(_urdf_without_geometry(system.urdf))
    except Exception as exc:  # MuJoCo raises ValueError with its parser's message
        raise ModelError(f"MuJoCo cannot import the URDF: {exc}", file=system.urdf) from None
    names = [j.name for j in spec.joints]
    if sorted(names) != sorted(system.joint_names):
        raise ConfigError(
            f"MuJoCo's joints {names} are not the system's {system.joint_names}",
            field="urdf",
            expected="a URDF MuJoCo imports joint for joint",
        )
    passive = {p.name: p for p in system.passive}
    for j in spec.joints:
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        # the URDF's effort limit becomes an actuator force clamp in MuJoCo; the plan and
        # the project's replay apply u unclamped (limits are the task's business)
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.armature = 0.0
        j.frictionloss = 0.0
        p = passive.get(j.name)
        _set_coefficient(j, "stiffness", p.stiffness if p else 0.0)
        _set_coefficient(j, "damping", p.damping if p else 0.0)
        j.springref = p.rest if p else 0.0
    kp = np.zeros(system.nu) if kp is None else kp
    kd = np.zeros(system.nu) if kd is None else kd
    for i, name in enumerate(system.actuated):
        spec.add_actuator(
            name=f"motor_{name}",
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, -float(kp[i]), -float(kd[i])] + [0.0] * 7,
        )
    for c in system.closures:
        _add_closure(spec, system, c, timestep)
    spec.option.gravity = np.asarray(system.model.gravity.linear, dtype=float)
    spec.option.timestep = timestep
    spec.option.integrator = (
        mujoco.mjtIntegrator.mjINT_RK4 if integrator == "RK4" else mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    )
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ModelError(f"MuJoCo cannot compile the URDF: {exc}", file=system.urdf) from None
    return model, [model.joint(i).name for i in range(model.njnt)]


def _set_coefficient(joint, name: str, value: float) -> None:
    """Set a joint's linear stiffness or damping: a number in MuJoCo 3, the first of the
    polynomial's coefficients in MuJoCo 4 (the others, the nonlinear terms, zero)."""
    if np.ndim(getattr(joint, name)):
        coeffs = np.zeros(np.size(getattr(joint, name)))
        coeffs[0] = value
        setattr(joint, name, coeffs)
    else:
        setattr(joint, name, value)


def _add_closure(spec, system: System, closure, timestep: float) -> None:
    """A ``connect`` (point, planar point) or ``weld`` equality between sites at the
    closure's two frames."""
    import mujoco

    sites = []
    for fid in (closure.frame_a_id, closure.frame_b_id):
        frame = system.model.frames[fid]
        body_name, placement = _body_of_frame(system.model, fid)
        body = spec.body(body_name)
        if body is None:
            raise ConfigError(
                f"closure '{closure.name}': frame '{frame.name}' has no MuJoCo body",
                field=f"closures.{closure.name}",
                expected="closure frames on URDF links",
            )
        site = body.add_site(
            name=f"closure_{closure.name}_{frame.name}",
            pos=placement.translation,
            quat=pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]],
        )
        sites.append(site.name)
    kind = mujoco.mjtEq.mjEQ_WELD if closure.kind == "weld" else mujoco.mjtEq.mjEQ_CONNECT
    spec.add_equality(
        type=kind,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        name1=sites[0],
        name2=sites[1],
        solref=[_EQ_TIMECONST_STEPS * timestep, 1.0],
        solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
    )


def _body_of_frame(model: pin.Model, fid: int) -> tuple[str, pin.SE3]:
    """The URDF link (BODY frame) that carries frame ``fid``, and the frame's placement in it."""
    frame = model.frames[fid]
    placement = pin.SE3.Identity()
    while frame.type != pin.FrameType.BODY:
        placement = frame.placement * placement if frame.type != pin.FrameType.JOINT else placement
        if frame.parentFrame == fid or frame.type == pin.FrameType.JOINT:
            raise ConfigError(
                f"frame '{frame.name}' is not on a URDF link",
                field="closures",
                expected="closure frames on URDF links",
            )
        parent = model.frames[frame.parentFrame]
        if parent.type == pin.FrameType.BODY:
            placement = parent.placement.inverse() * frame.placement
            return parent.name, placement
        fid, frame = frame.parentFrame, parent
    return frame.name, placement


# ---------------------------------------------------------- state mapping
class _StateMap:
    """Between Pinocchio's ``(q, v)`` and MuJoCo's ``(qpos, qvel)``, joint by joint."""

    def __init__(self, system: System, model, names: list[str]) -> None:
        self.pin_model = system.model
        self.rows = []  # (pinocchio idx_q, nq, idx_v, mujoco qposadr, dofadr)
        for i, name in enumerate(names):
            jm = system.model.joints[system.model.getJointId(name)]
            if jm.nv != 1 or jm.nq not in (1, 2):
                raise ConfigError(
                    f"joint '{name}' ({jm.shortname()}) is not replayed in MuJoCo",
                    field="joints",
                    expected="revolute, continuous or prismatic",
                )
            self.rows.append((jm.idx_q, jm.nq, jm.idx_v, int(model.jnt_qposadr[i]), int(model.jnt_dofadr[i])))
        self.nq_mj, self.nv_mj = model.nq, model.nv

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qpos, qvel = np.zeros(self.nq_mj), np.zeros(self.nv_mj)
        for iq, nq, iv, aq, av in self.rows:
            qpos[aq] = q[iq] if nq == 1 else math.atan2(q[iq + 1], q[iq])
            qvel[av] = v[iv]
        return qpos, qvel

    def to_pinocchio(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, v = pin.neutral(self.pin_model), np.zeros(self.pin_model.nv)
        for iq, nq, iv, aq, av in self.rows:
            if nq == 1:
                q[iq] = qpos[aq]
            else:
                q[iq : iq + 2] = (math.cos(qpos[aq]), math.sin(qpos[aq]))
            v[iv] = qvel[av]
        return q, v


# ------------------------------------------------------------------ replay
def mujoco_replay(
    result: Result, system: System, options: MujocoOptions | None = None, reference=None, progress=None
) -> MujocoReplay:
    """Drive MuJoCo's model of ``system`` with the planned ``u`` of ``result``.

    Args:
        result: a plan in the minimal coordinates of ``system``.
        reference: the task's ``y_d(t)`` (needed for ``samples_per_interval > 1``).
        progress: called with the number of grid intervals done (for a progress bar).

    Returns:
        The replay; ``stats`` as in :func:`ffplanner.analysis.replay.replay` (``labels``,
        ``outputs`` with ``max``, ``rms``, ``t_max``, ``unit``;
        ``max_state_deviation_at_nodes``), plus ``steps`` and ``wall_time_s``.

    Raises:
        ConfigError: bad options, a system MuJoCo cannot represent (see
            :func:`compile_model`); FFPlannerError: the simulation blows up.
    """
    import mujoco

    options = options or MujocoOptions()
    m = options.samples_per_interval
    if m > 1 and reference is None:
        raise ConfigError(
            "sampling between nodes needs the task's reference y_d(t)",
            field="samples_per_interval",
            expected="1, or pass the task",
        )
    if result.q.shape[1] != system.nq or list(result.actuator_names) != list(system.actuated):
        raise ConfigError(
            "the run does not fit the system", field="system", expected="the system the run was planned with"
        )
    wall0 = time.perf_counter()
    nu = system.nu
    kp, kd = gains(options.kp, nu, "kp"), gains(options.kd, nu, "kd")
    model, names = compile_model(system, options.timestep, options.integrator, kp, kd)
    data = mujoco.MjData(model)
    smap = _StateMap(system, model, names)
    pm = system.model
    act_mj = [model.actuator(f"motor_{n}").id for n in system.actuated]
    act_qpos = [int(model.jnt_qposadr[model.actuator_trnid[i, 0]]) for i in act_mj]
    act_v = system.actuated_v
    pd = options.has_pd
    ff = 1.0 if options.feedforward else 0.0
    tk, Q, V, QDD, U = result.t, result.q, result.v, result.qdd, result.u
    euclid = system.is_euclidean
    N = len(tk)

    def planned(k, s, h):
        if euclid:
            return (
                hermite(Q[k], Q[k + 1], V[k], V[k + 1], s, h),
                hermite(V[k], V[k + 1], QDD[k], QDD[k + 1], s, h),
            )
        s2, s3 = s * s, s * s * s
        d = (
            (s3 - 2 * s2 + s) * h * V[k]
            + (-2 * s3 + 3 * s2) * pin.difference(pm, Q[k], Q[k + 1])
            + (s3 - s2) * h * V[k + 1]
        )
        return pin.integrate(pm, Q[k], d), hermite(V[k], V[k + 1], QDD[k], QDD[k + 1], s, h)

    def control(k, s, h, q, v):
        """The force the actuators apply: feed-forward plus PD [N or N m]."""
        u = ff * (U[k] + s * (U[k + 1] - U[k]))
        if pd:
            qr, vr = planned(k, s, h)
            dq = (qr - q) if euclid else pin.difference(pm, q, qr)
            u = u + kp * dq[act_v] + kd * (vr[act_v] - v[act_v])
        return u

    def ctrl(k, s, h):
        """MuJoCo's ``ctrl`` for the affine actuators: ``u_ff + kp (q + (q_p ⊖ q)) + kd v_p``,
        so that ``ctrl − kp q − kd q̇`` is the PD law with MuJoCo's own ``q``, ``q̇``."""
        u = ff * (U[k] + s * (U[k + 1] - U[k]))
        if not pd:
            return u
        q, _ = smap.to_pinocchio(data.qpos, data.qvel)
        qr, vr = planned(k, s, h)
        dq = (qr - q) if euclid else pin.difference(pm, q, qr)
        return u + kp * (data.qpos[act_qpos] + dq[act_v]) + kd * vr[act_v]

    v0 = V[0].copy()
    if system.nlam:  # the plan meets B v = 0 only approximately at the start: project
        B = system.closure(Q[0])[1]
        v0 = v0 - np.linalg.pinv(B) @ (B @ v0)
    data.qpos[:], data.qvel[:] = smap.to_mujoco(Q[0], v0)
    mujoco.mj_forward(model, data)
    ts, qs, vs = [float(tk[0])], [Q[0].copy()], [v0]
    steps = 0
    for k in range(N - 1):
        h = float(tk[k + 1] - tk[k])
        per_sample = max(1, math.ceil(h / (m * options.timestep) - 1e-9))
        dt = h / (m * per_sample)
        model.opt.timestep = dt
        n = m * per_sample
        for i in range(n):
            data.ctrl[act_mj] = ctrl(k, (i + 0.5) / n, h)
            mujoco.mj_step(model, data)
            steps += 1
            if (i + 1) % per_sample == 0:
                q, v = smap.to_pinocchio(data.qpos, data.qvel)
                ts.append(float(tk[k]) + (i + 1) * dt)
                qs.append(q)
                vs.append(v)
        if not np.all(np.isfinite(data.qpos)):
            raise FFPlannerError(f"MuJoCo replay: the state blew up in [{tk[k]:.4f}, {tk[k + 1]:.4f}] s")
        if progress is not None:
            progress(k + 1)
    t = np.array(ts)
    t[::m] = tk  # the node times exactly (no summation round-off)
    q, v = np.array(qs), np.array(vs)
    kk = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, N - 2)
    uu = np.array(
        [
            control(k, s, tk[k + 1] - tk[k], qi, vi)
            for k, s, qi, vi in zip(kk, (t - tk[kk]) / (tk[kk + 1] - tk[kk]), q, v, strict=True)
        ]
    )
    y = np.array([system.output(qq) for qq in q])
    y_des = reference(t)[0] if reference is not None else result.y_des.copy()
    labels = system.output_labels()
    groups = {
        o.name: list(range(system.output_slice(o.name).start, system.output_slice(o.name).stop))
        for o in system.outputs
    }
    out = MujocoReplay(
        t=t, q=q, v=v, u=uu, y=y, y_des=y_des, output_labels=labels, output_groups=groups, options=options
    )
    out.stats = _stats(system, out, Q, V, m)
    out.stats["steps"] = steps
    # the same record as the Pinocchio replay's (which integrator ran)
    out.stats["integrator"] = {"method": options.integrator, "max_step_s": options.timestep}
    out.stats["nodes"] = N
    out.stats["wall_time_s"] = time.perf_counter() - wall0
    if system.nlam:
        out.stats["max_closure_violation"] = float(max(np.abs(system.closure(qq)[0]).max() for qq in q))
    return out


def _stats(system: System, r: MujocoReplay, Q, V, m: int) -> dict[str, Any]:
    stats = deviation_stats(r, system)
    nodes = np.arange(0, len(r.t), m)
    dq = [pin.difference(system.model, b, a) for a, b in zip(r.q[nodes], Q, strict=True)]
    stats["max_state_deviation_at_nodes"] = {
        "q": float(np.abs(dq).max()),
        "v": float(np.abs(r.v[nodes] - V).max()),
    }
    return stats
