"""Which velocities the rest rows stop: ``rest: {start: …, end: …}`` less the rows that
other rows already imply.

A Jacobian with the same row twice has lost rank, and then the SQP's multipliers and
stationarity measure run away. docs/solver.md ("Rows that would repeat others") has the
cases with their figures. One test covers them all: at each end, a rest row is kept
only if it is independent of the velocity-level rows that hold at that node anyway. The
test is a rank test at the guess's seed pose. The candidates are tried in one order:
passive joints with a spring, then with a damper, then the other passive ones, then
the actuated ones.

The rows that hold anyway:

- **At the first node**, the rows the transcription writes on ``v_1`` alone:
  - the velocity-level closure ``B(q_1) v_1 = 0`` of a consistent start;
  - where the path starts at rest, the stabilized servo rows ``J_y v_1 = ẏ_d = 0``.

  When the rest rows and ``B`` together stop every velocity, every velocity gets its
  row and the NLP drops the start closure. Those rows hold already, so the closure
  would repeat m of them.
- **At the last node, where the path ends at rest**, the velocities follow from the
  nodes before. With the outputs held and the loops closed, ``J_y v_N = 0`` and
  ``B v_N = 0`` hold whether or not the transcription writes them. So at most
  ``nv − m − ny`` velocities are left to stop. On an open chain with as many actuators
  as output components, ``end: all`` therefore stops the passive joints only.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ffplanner.model.system import System
from ffplanner.model.urdf_model import with_joint_values
from ffplanner.problem.limits import Rest

#: a rest row whose component outside the span of the rows before it is smaller than
#: this (relative, every row scaled to unit length) repeats them
_DEPENDENT = 1e-6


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
    stabilized: bool,
    yd_start: np.ndarray,
    yd_end: np.ndarray,
    seed: dict[str, float] | None = None,
) -> RestRows:
    """The rest rows of a transcription.

    Args:
        system: the system, minimal or absolute.
        rest: the task's rest setting.
        stabilized: whether the servo rows are stabilized.
        yd_start, yd_end: the desired output velocities at the first and the last node.
        seed: the guess's seed pose (joint: value [rad or m]). The rank tests are made
            there.
    """
    nv, m = system.nv, system.nlam  # m closure rows
    passive = np.asarray(system.passive_v, dtype=int)

    def requested(end: bool) -> np.ndarray:
        return passive if rest.at(end) == "passive" else np.arange(nv)

    @functools.cache
    def rows() -> tuple[np.ndarray, np.ndarray]:  # J_y and B at the seed pose
        q = seed_pose(system, seed)
        B = system.closure(q)[1] if m else np.zeros((0, nv))
        return np.atleast_2d(system.output_jacobian(q)), np.atleast_2d(B)

    start, end, all_at_start = np.zeros(0, dtype=int), np.zeros(0, dtype=int), False
    if rest.start:
        start = requested(False)
        held: list[np.ndarray] = []
        if m:
            _, B = rows()
            all_at_start = spans_all([B, np.eye(nv)[start]])
            if all_at_start:
                start = np.arange(nv)  # with B, the rest rows stop every velocity
            else:
                held.append(B)
        else:
            all_at_start = len(start) == nv
        if stabilized and np.allclose(yd_start, 0.0):
            held.append(rows()[0])
        start = independent(order(system, start), held) if held else start
    if rest.end:
        end = requested(True)
        if np.allclose(yd_end, 0.0):
            Jy, B = rows()
            # the held outputs stop the actuated velocities only where the actuators have
            # no motion of their own left (a redundant arm's self-motion keeps its rows)
            implied = stabilized or spans_all([Jy, B, np.eye(nv)[passive]])
            end = independent(order(system, end), [Jy, B] if implied else [B])
    return RestRows(np.sort(start), np.sort(end), all_at_start)


def seed_pose(system, seed: dict[str, float] | None) -> np.ndarray:
    """The configuration the guess starts from: the springs' rest pose with the seed's
    joint values (absolute coordinates: that pose of the minimal tree, mapped)."""
    if isinstance(system, System):
        return with_joint_values(system.model, system.q_rest, seed or {})
    minimal = system.minimal
    return system.from_minimal(with_joint_values(minimal.model, minimal.q_rest, seed or {}))


def order(system, want: np.ndarray) -> list[np.ndarray]:
    """``want`` in the groups rest rows are kept from: passive joints with a spring,
    with a damper, the other passive ones, the actuated ones (empty groups left out)."""
    K, D = np.asarray(system.K), np.asarray(system.D)
    passive = np.isin(want, system.passive_v)
    keys = [passive & (K[want] > 0), passive & (K[want] <= 0) & (D[want] > 0)]
    keys += [passive & (K[want] <= 0) & (D[want] <= 0), ~passive]
    return [np.asarray(want[k], dtype=int) for k in keys if k.any()]


def independent(groups: list[np.ndarray], held: list[np.ndarray]) -> np.ndarray:
    """The velocities of ``groups``, a group at a time, whose unit rows are independent
    of the rows ``held`` (each ``(k, nv)``) and of the unit rows kept before them.
    Within a group the row with the largest part outside the rows so far comes first
    (a pivoted Gram–Schmidt), so the rows ``held`` are left the velocities they fix
    best (on a redundant arm, the joints that move the hand most)."""
    basis = _orthonormal_rows(np.vstack(held))
    kept: list[int] = []
    for group in groups:
        rest = [int(i) for i in group]
        while rest:
            E = np.zeros((len(rest), basis.shape[1]))
            E[np.arange(len(rest)), rest] = 1.0
            R = E - (E @ basis.T) @ basis
            norms = np.linalg.norm(R, axis=1)
            best = int(np.argmax(norms))
            if norms[best] <= _DEPENDENT:
                break  # the group's other rows repeat those so far
            kept.append(rest.pop(best))
            basis = np.vstack([basis, R[best] / norms[best]])
    return np.asarray(kept, dtype=int)


def spans_all(held: list[np.ndarray]) -> bool:
    """Whether the rows ``held`` (each ``(k, nv)``) together fix every velocity."""
    M = np.vstack(held)
    return len(_orthonormal_rows(M)) == M.shape[1]


def _orthonormal_rows(M: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the row space of ``M``, each row of ``M`` scaled to unit
    length first (a row in m and one in rad weigh the same)."""
    norms = np.linalg.norm(M, axis=1)
    M = M[norms > 0] / norms[norms > 0, None]
    if not len(M):
        return np.zeros((0, M.shape[1]))
    _, s, vt = np.linalg.svd(M, full_matrices=False)
    return vt[s > _DEPENDENT * s[0]]
