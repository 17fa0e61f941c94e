"""Which velocities the rest rows stop: ``rest: {start: …, end: …}`` less the rows that
other blocks already imply.

A Jacobian with the same row twice has lost rank, and the SQP's multipliers and
stationarity measure run away; docs/solver.md ("Rows that would repeat others") has
each case with its figures:

- at the first node, on a closed-loop machine, the m rows ``B(q_1) v_1 = 0`` on the
  velocities the rest rows leave free stop those too when there are at most m of them:
  the rest rows then cover every velocity (and the NLP drops the start closure);
- at an end where the path is at rest, stabilized servo rows ``J_y v = ẏ_d = 0`` pin ny
  velocities of joints that move the outputs: the rest rows leave those out;
- at the last node of a closed-loop machine the velocities follow from the nodes before,
  and with the outputs held and the loops closed only ``nv − m − ny`` of them (the
  internal motion) are left to stop: the rest rows cover that many passive joints.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ffplanner.model.output_kinematics import support_velocities
from ffplanner.model.system import System
from ffplanner.model.urdf_model import with_joint_values
from ffplanner.problem.limits import Rest


@dataclass(frozen=True)
class RestRows:
    """The velocity indices whose rest rows are written at the first and the last node,
    and whether every velocity rests at the first (then ``B(q_1) v_1 = 0`` is implied)."""

    start: np.ndarray
    end: np.ndarray
    all_at_start: bool


def rest_rows(
    system,
    rest: Rest,
    m: int,
    nu: int,
    ny: int,
    stabilized: bool,
    yd_start: np.ndarray,
    yd_end: np.ndarray,
    seed: dict[str, float] | None = None,
) -> RestRows:
    """The rest rows of a transcription: ``system`` (minimal or absolute), its ``m``
    closure rows, ``nu`` controls and ``ny`` output components, whether the servo rows
    are stabilized, the desired output velocities at the first and last node, and the
    guess's seed pose (joint: value [rad or m]; where the output Jacobian decides)."""
    nv = system.nv
    passive = np.asarray(system.passive_v, dtype=int)

    def requested(end: bool) -> np.ndarray:
        return passive if rest.at(end) == "passive" else np.arange(nv)

    @functools.cache
    def branch() -> np.ndarray | None:  # the same at both ends (read at the seed pose)
        return output_branch(system, m, nu, ny, seed)

    def pinned(want: np.ndarray, yd: np.ndarray) -> np.ndarray:
        if not (stabilized and nu >= ny and np.allclose(yd, 0.0)):
            return want
        b = branch()
        return want if b is None else np.setdiff1d(want, b)

    want = requested(False)
    if m and rest.start and len(want) + m >= nv:
        want = np.arange(nv)  # the closure rows stop the velocities the rest rows leave
    end = requested(True)
    if m and isinstance(system, System) and np.allclose(yd_end, 0.0):
        end = internal_motion(system, end, m, ny)
    return RestRows(pinned(want, yd_start), pinned(end, yd_end), bool(rest.start) and len(want) == nv)


def internal_motion(system: System, want: np.ndarray, m: int, ny: int) -> np.ndarray:
    """``nv − m − ny`` of the velocities ``want`` (the passive joints with a spring first,
    then with a damper, then the other passive ones, then the actuated): what is left
    to stop at the last node of a closed-loop machine with its outputs held (the 3-RPR:
    its elastic joint; the four-bar, a fully actuated loop: none)."""
    n_z = max(system.nv - m - ny, 0)
    K, D = system.K, system.D
    passive = set(int(i) for i in system.passive_v)
    order = sorted(want, key=lambda i: (int(i) not in passive, K[i] <= 0, D[i] <= 0, i))
    return np.sort(np.asarray(order[:n_z], dtype=int))


def output_branch(system, m: int, nu: int, ny: int, seed: dict[str, float] | None) -> np.ndarray | None:
    """ny velocities on which the stabilized rows ``J_y v = 0`` are invertible: the
    actuated ones with as many actuators as output components and no loop closures (the
    guess checks them); else, among the joints that move the outputs (on a machine cut
    open at its loops the other branches' actuators do not), actuated first, the first
    that raise the rank of ``J_y`` at the seed pose (a redundant arm: three of the
    Panda's six actuated joints for the hand's position). ``None`` in absolute
    coordinates (no tree to read them from) or where the seed pose leaves ``J_y`` short
    of rank ny (the rows then stay)."""
    if not m and nu == ny:
        return np.asarray(system.actuated_v, dtype=int)
    if not isinstance(system, System):
        return None
    support = support_velocities(system.model, system.outputs)
    act = np.isin(support, system.actuated_v)
    order = np.concatenate([support[act], support[~act]])
    J = system.output_jacobian(with_joint_values(system.model, system.q_rest, seed or {}))
    scale = max(float(np.linalg.norm(J, 2)), 1e-300)
    chosen: list[int] = []
    for j in order:
        trial = chosen + [int(j)]
        if np.linalg.matrix_rank(J[:, trial], tol=1e-6 * scale) == len(trial):
            chosen = trial
        if len(chosen) == ny:
            return np.asarray(chosen, dtype=int)
    return None
