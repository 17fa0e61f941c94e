"""The file formats of an export: CSV, JSON, NPZ and a ROS 2 bag of one
``trajectory_msgs/JointTrajectory`` (written and read with ``rosbags``), each written
from a :class:`Table` of samples to a path the caller renames into place."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

TOPIC = "/joint_trajectory_controller/joint_trajectory"
MSGTYPE = "trajectory_msgs/msg/JointTrajectory"

INTERPOLATION = (
    "q, v: cubic Hermite between nodes (slopes v, qdd); u, a (= qdd): piecewise "
    "linear, as the replay applies u"
)


@dataclass
class Table:
    """Samples of a plan: ``t`` (M,) [s]; ``u`` (M, nu) [N or N m]; ``q`` (M, nv) joint
    positions as angles/lengths [rad or m]; ``v`` (M, nv) [rad/s or m/s]; ``a`` (M, nv)
    accelerations ``qdd`` [rad/s² or m/s²]. ``units`` maps each column name to its unit."""

    t: np.ndarray
    u: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    actuator_names: list[str]
    q_names: list[str]
    v_names: list[str]
    units: dict[str, str]
    actuated_columns: list[int]  # columns of q/v/a that belong to the actuated joints
    rate: float

    def columns(self) -> list[str]:
        """``t, u.<actuator>…, q.<joint>…, v.<joint>…, a.<joint>…``."""
        return (
            ["t"]
            + [f"u.{n}" for n in self.actuator_names]
            + [f"q.{n}" for n in self.q_names]
            + [f"v.{n}" for n in self.v_names]
            + [f"a.{n}" for n in self.v_names]
        )

    def matrix(self) -> np.ndarray:
        """All columns side by side, shape (M, 1 + nu + 3 nv)."""
        return np.column_stack([self.t, self.u, self.q, self.v, self.a])


def _header_comment(table: Table, source: str | None) -> str:
    units = ", ".join(f"{c} [{table.units[c]}]" for c in table.columns())
    src = f" of {source}" if source else ""
    return (
        f"# ffplanner export{src} at {table.rate:g} Hz; {INTERPOLATION}; continuous joints "
        f"as angles atan2(sin, cos) unwrapped; units: {units}\n"
    )


def _write_csv(table: Table, path: Path, source: str | None) -> None:
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(_header_comment(table, source))
        f.write(",".join(table.columns()) + "\n")
        np.savetxt(f, table.matrix(), delimiter=",", fmt="%.12g")


def _doc(table: Table, source: str | None) -> dict[str, Any]:
    return {
        "rate_hz": table.rate,
        "interpolation": INTERPOLATION,
        "units": table.units,
        "actuator_names": table.actuator_names,
        "q_names": table.q_names,
        "v_names": table.v_names,
        **({"run": source} if source else {}),
    }


def _write_json(table: Table, path: Path, source: str | None) -> None:
    doc = _doc(table, source)
    doc.update(
        t=table.t.tolist(), u=table.u.tolist(), q=table.q.tolist(), v=table.v.tolist(), a=table.a.tolist()
    )
    path.write_text(json.dumps(doc) + "\n", encoding="utf-8")


def _write_npz(table: Table, path: Path, source: str | None) -> None:
    with open(path, "wb") as f:  # a file object: numpy appends no '.npz' to the name
        np.savez(
            f,
            t=table.t,
            u=table.u,
            q=table.q,
            v=table.v,
            a=table.a,
            actuator_names=np.array(table.actuator_names),
            q_names=np.array(table.q_names),
            v_names=np.array(table.v_names),
            info=np.array(json.dumps(_doc(table, source))),
        )


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _write_bag(table: Table, path: Path, source: str | None) -> None:
    from rosbags.rosbag2 import Writer

    ts = _typestore()
    Traj = ts.types[MSGTYPE]
    Point = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Duration = ts.types["builtin_interfaces/msg/Duration"]
    cols = table.actuated_columns
    points = []
    for i, ti in enumerate(table.t):
        ns = int(round(float(ti) * 1e9))
        points.append(
            Point(
                positions=np.ascontiguousarray(table.q[i, cols], dtype=np.float64),
                velocities=np.ascontiguousarray(table.v[i, cols], dtype=np.float64),
                accelerations=np.ascontiguousarray(table.a[i, cols], dtype=np.float64),
                effort=np.ascontiguousarray(table.u[i], dtype=np.float64),
                time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
            )
        )
    # stamp 0: a joint_trajectory_controller starts a zero-stamped trajectory on receipt
    msg = Traj(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(table.actuator_names),
        points=points,
    )
    with Writer(path, version=8) as writer:
        conn = writer.add_connection(TOPIC, MSGTYPE, typestore=ts)
        writer.write(conn, 0, ts.serialize_cdr(msg, MSGTYPE))


def read_ros2(path: str | Path) -> list[Any]:
    """The ``JointTrajectory`` messages of a rosbag2 folder (read with ``rosbags``)."""
    from rosbags.rosbag2 import Reader

    ts = _typestore()
    msgs = []
    with Reader(Path(path)) as reader:
        for conn, _stamp, raw in reader.messages():
            if conn.msgtype == MSGTYPE:
                msgs.append(ts.deserialize_cdr(raw, MSGTYPE))
    return msgs


#: format name → writer of ``(table, path, source)``: the run folder named in the headers
WRITERS: dict[str, Callable[[Table, Path, str | None], None]] = {
    "csv": _write_csv,
    "ros2": _write_bag,
    "npz": _write_npz,
    "json": _write_json,
}
