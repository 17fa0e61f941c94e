"""Plan unseen example-robot-data arms with one elastic joint, with default settings.

For each arm of ``scripts/arms_catalog.yaml`` the script writes a ``system.yaml`` and
a ``task.yaml`` into ``OUT/<arm>/`` and plans it as ``python3 -m ffplanner plan TASK --out
DIR`` would (the package's defaults; nothing tuned per arm), then replays the plan with
PD (kp 100, kd 20) and with PD alone and prints one table row per arm. What is set per
arm is what a user would set: the elastic joint, the joints locked (grippers, other
limbs), the output frame, a seed pose on the wanted inverse-kinematics branch and a
short path. Derived, not chosen:

- the spring: relaxed at the seed's angle (gravity deflects it; the guess finds the
  static equilibrium), stiffness so that gravity deflects it at most 0.05 rad and its
  joint mode (the rest of the arm held) is at least 5 Hz, 10 % damping of that mode;
- the output: the frame's position (x, y, z, or the arm's ``pos`` on planar arms) plus
  as many orientation components (in the start orientation's axes) as the actuators
  allow, those whose Jacobian over the actuated joints is best conditioned at the seed;
- pre/post-actuation: the zero-dynamics advice (5 time constants) of a first build,
  rounded up to 0.1 s, at least 0.3 s and at most 2 s; 40 nodes per second.

Usage: ``PYTHONPATH=$PWD python3 scripts/arms.py OUT [ARM ...] [--rest] [-v]`` (``--rest``
adds ``rest: {start: all, end: passive}`` to every task, ``-v`` logs the SQP's iterations
and strategy switches). ``OUT/table.json`` gets the rows.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

import ffplanner
from ffplanner.analysis.replay import ReplayOptions, replay
from ffplanner.analysis.zero_dynamics import check_horizon
from ffplanner.model import robots
from ffplanner.model.load import load_system
from ffplanner.model.urdf_model import frame_id, with_joint_values
from ffplanner.planner import build
from ffplanner.transcription.guess import rigid_guess

#: the arms, as a user would set them up (scripts/arms_catalog.yaml)
CATALOG = Path(__file__).with_name("arms_catalog.yaml")
ARMS: dict[str, dict] = yaml.safe_load(CATALOG.read_text(encoding="utf-8"))


def _pose(model: pin.Model, seed: dict[str, float]) -> np.ndarray:
    """The neutral pose with the seed's joints that the (locked) model still has."""
    kept = {name: val for name, val in seed.items() if model.existJointName(name)}
    return with_joint_values(model, pin.neutral(model), kept)


def _tool(arm: dict) -> dict:
    """The tool point's output: the frame's position components ``pos`` (default x, y, z),
    at ``offset`` [m] in the frame when given."""
    out: dict = {"frame": arm["frame"], "components": list(arm.get("pos", ["x", "y", "z"]))}
    if arm.get("offset"):
        out["offset"] = list(arm["offset"])
    return out


def locked(arm: dict) -> dict[str, float]:
    """The locked joints: ``locked``, or with ``arm_joints`` every joint but those (a
    humanoid's other limbs), at ``locked`` or 0 rad clipped into the URDF's limits."""
    values = dict(arm.get("locked", {}))
    if "arm_joints" not in arm:
        return values
    model = pin.buildModelFromUrdf(str(robots.urdf_path(arm["robot"])))
    out = {}
    for j in range(1, model.njoints):
        name, jm = model.names[j], model.joints[j]
        if name in arm["arm_joints"]:
            continue
        v = values.get(name, 0.0)
        if jm.nq == 1 and model.lowerPositionLimit[jm.idx_q] < model.upperPositionLimit[jm.idx_q]:
            v = min(max(v, model.lowerPositionLimit[jm.idx_q]), model.upperPositionLimit[jm.idx_q])
        out[name] = float(v)
    return out


def derive(arm: dict) -> dict:
    """Spring, reference orientation, orientation components and path from the seed."""
    lock = locked(arm)  # reads the URDF for arm_joints: once per arm, kept in the result
    tmp = load_system(
        arm["robot"],
        {arm["elastic"]: {"stiffness": 1.0, "damping": 0.0}},
        {"tool": _tool(arm)},
        locked=lock,
    )
    model = tmp.model
    data = model.createData()
    q = _pose(model, arm["seed"])
    jid = model.getJointId(arm["elastic"])
    iv = model.joints[jid].idx_v
    g = pin.computeGeneralizedGravity(model, data, q)[iv]
    m_jj = pin.crba(model, data, q)[iv, iv]
    c = max(abs(g) / 0.05, m_jj * (2 * math.pi * 5.0) ** 2)
    c = float(f"{c:.2g}")
    d = float(f"{2 * 0.1 * math.sqrt(c * m_jj):.2g}")
    fid = frame_id(model, arm["frame"])
    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    oMf = data.oMf[fid]
    p0 = tmp.output(q)  # the tool point's position components
    rpy = pin.rpy.matrixToRpy(oMf.rotation)
    jp = tmp.output_jacobian(q)
    jw = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[3:]
    act = [k for k in range(model.nv) if k != iv]
    if len(act) < len(p0):
        # a planar arm or a finger: give it fewer position components ("pos")
        raise SystemExit(
            f"{arm['robot']}: {len(act)} actuated joint(s) besides the elastic one for "
            f"{len(p0)} position components; set 'pos' to at most {len(act)} of x, y, z"
        )
    n_rot = min(3, len(act) - len(p0))
    best = None
    for comps in itertools.combinations(range(3), n_rot):
        jac = np.vstack([jp, jw[list(comps)]])[:, act]
        s = np.linalg.svd(jac, compute_uv=False)
        if best is None or s[-1] / s[0] > best[0]:
            best = (s[-1] / s[0], comps)
    comps = ["xyz"[i] for i in best[1]]
    kind = arm["path"][0]
    if kind == "line":
        e = np.asarray(arm["path"][1], float)
        path = {
            "type": "line",
            "start": p0.tolist(),
            "end": (p0 + arm["path"][2] * e / np.linalg.norm(e)).tolist(),
        }
    else:
        _, r, ang, e1, e2 = arm["path"]
        e1 = np.asarray(e1, float)
        path = {
            "type": "arc",
            "center": (p0 + r * e1).tolist(),
            "radius": r,
            "start_angle": 180.0,
            "end_angle": 180.0 - ang,
            "axes": [e1.tolist(), [float(x) for x in e2]],
        }
    return dict(
        stiffness=c,
        damping=d,
        gravity_torque=float(g),
        inertia=float(m_jj),
        rpy=rpy.tolist(),
        components=comps,
        path=path,
        rest=float(q[model.joints[jid].idx_q]),
        conditioning=float(best[0]),
        locked=lock,
    )


def write(
    arm_name: str, arm: dict, der: dict, folder: Path, pre: float, post: float, rest: str | None
) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    system = {
        "name": arm_name,
        "robot": arm["robot"],
        "gravity": [0.0, 0.0, -9.81],
        "passive": {
            arm["elastic"]: {"stiffness": der["stiffness"], "damping": der["damping"], "rest": der["rest"]}
        },
        "outputs": {
            "tool": _tool(arm),
            "tool_rot": {
                "frame": arm["frame"],
                "kind": "orientation",
                "components": der["components"],
                "reference_rpy": der["rpy"],
            },
        },
    }
    if der["locked"]:
        system["locked"] = der["locked"]
    nodes = max(60, int(round(40 * (pre + 1.0 + post))))
    task = {
        "name": f"{arm_name}_path",
        "system": "system.yaml",
        "horizon": {"pre": pre, "motion": 1.0, "post": post, "nodes": nodes},
        "time_law": "quintic",
        "paths": {"tool": der["path"], "tool_rot": {"type": "hold", "point": [0.0] * len(der["components"])}},
        "objective": [{"type": "passive_motion", "joints": [arm["elastic"]], "weight": 1.0}],
        "initial_guess": {"seed": arm["seed"]},
    }
    if not der["components"]:  # no actuator left for an orientation component
        del system["outputs"]["tool_rot"], task["paths"]["tool_rot"]
    if rest == "both":
        task["rest"] = {"start": "all", "end": "passive"}
    elif rest == "start":
        task["rest"] = {"start": "all"}
    (folder / "system.yaml").write_text(yaml.safe_dump(system, sort_keys=False))
    (folder / "task.yaml").write_text(yaml.safe_dump(task, sort_keys=False))
    return folder / "task.yaml"


def advice(task_path: Path) -> tuple[float, float]:
    task = ffplanner.load_task(task_path).override(tol=0)
    nlp = build(task.problem, task.transcription)
    adv = check_horizon(nlp, rigid_guess(nlp, task.problem.seed))
    return (adv.pre, adv.post) if adv is not None else (float("nan"), float("nan"))


def zigzag(u: np.ndarray) -> np.ndarray:
    """Per actuator: 95th percentile of |u_k − (u_{k−1} + u_{k+1})/2| over max |u|."""
    return np.percentile(np.abs(u[1:-1] - 0.5 * (u[:-2] + u[2:])), 95, axis=0) / np.abs(u).max(axis=0)


def run(arm_name: str, out: Path, rest: str | None, check_only: bool = False) -> dict:
    arm = ARMS[arm_name]
    der = derive(arm)
    folder = out / arm_name
    probe = write(arm_name, arm, der, folder, 0.3, 0.3, rest)
    pre_s, post_s = advice(probe)

    def clip(x: float) -> float:
        return 0.3 if not math.isfinite(x) else min(2.0, max(0.3, math.ceil(10 * x - 1e-9) / 10))

    pre, post = clip(pre_s), clip(post_s)
    if check_only:
        return dict(
            arm=arm_name, status="guess ok", advice=[pre_s, post_s], c=der["stiffness"], rot=der["components"]
        )
    task_path = write(arm_name, arm, der, folder, pre, post, rest)
    row = dict(
        arm=arm_name,
        robot=arm["robot"],
        elastic=arm["elastic"],
        c=der["stiffness"],
        d=der["damping"],
        g=der["gravity_torque"],
        rot=der["components"],
        pre=pre,
        post=post,
        advice=[pre_s, post_s],
    )
    task = ffplanner.load_task(task_path)
    t0 = time.perf_counter()
    try:
        r = ffplanner.plan(task)
    except ffplanner.errors.FFPlannerError as exc:
        row.update(status="error", error=str(exc)[:400], time=time.perf_counter() - t0)
        return row
    row.update(
        status=r.status.value,
        time=time.perf_counter() - t0,
        nodes=len(r.t),
        iterations=r.iterations,
        J=float(r.objective),
        zigzag=float(zigzag(r.u).max()),
        v_start=float(np.abs(r.v[0]).max()),
        v_end=float(np.abs(r.v[-1]).max()),
        v_end_passive=float(np.abs(r.v[-1, task.problem.system.passive_v]).max()),
        levels=[(lv.nodes, lv.iterations, lv.status) for lv in r.accuracy.levels] if r.accuracy else None,
        reason=r.accuracy.reason if r.accuracy else None,
    )
    s, ref = task.problem.system, task.problem.with_grid(r.t).reference
    opts = dict(kp=100.0, kd=20.0, samples_per_interval=4)
    try:
        ff_pd = replay(r, s, ReplayOptions(**opts), reference=ref)
        pd = replay(r, s, ReplayOptions(**opts, feedforward=False), reference=ref, check=False)
        row.update(
            pd_ff={o: float(ff_pd.max_deviation(o)) for o in s.output_names},
            pd_alone={o: float(pd.max_deviation(o)) for o in s.output_names},
        )
    except Exception as exc:  # a replay that fails is a row, not the end of the table
        row.update(replay_error=str(exc)[:300])
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("arms", nargs="*", default=list(ARMS))
    ap.add_argument("--rest", nargs="?", const="both", default=None, choices=["both", "start"])
    ap.add_argument("--check", action="store_true", help="only build the guess and the horizon advice")
    ap.add_argument(
        "-v", "--verbose", action="store_true", help="log the SQP iterations (J, viol, stat, step, strategy)"
    )
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if a.verbose:
        logging.getLogger("ffplanner.solvers.sqp").setLevel(logging.INFO)
    rows = []
    for name in a.arms:
        try:
            row = run(name, a.out, a.rest, a.check)
        except Exception as exc:  # one arm's failure (a bad seed, a frame) is a row
            row = dict(arm=name, status="script error", error=f"{type(exc).__name__}: {exc}"[:400])
        print(json.dumps(row), flush=True)
        rows.append(row)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "table.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
