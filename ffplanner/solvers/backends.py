"""The QP backends by name: each entry builds a :class:`~ffplanner.solvers.qp.QPBackend`
for one QP structure (the node of each unknown and row, the inequality count).

``basis`` (null-space method on a basis of the equality Jacobian, banded) solves the
equality-only QPs of most plans; ``nullspace`` adds the inequality rows of limits;
``kkt`` factorizes the full KKT matrix; ``proxsuite`` is ProxSuite's sparse solver.
``auto`` picks ``nullspace`` when there are inequality rows and ``basis`` otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ffplanner.solvers.qp import KKTQP, ProxSuiteQP, QPBackend
from ffplanner.solvers.qp_basis import BasisQP
from ffplanner.solvers.qp_bounds import BoundsQP


@dataclass(frozen=True)
class QPStructure:
    """What a backend is built for: ``var_node`` (n,) and ``row_node`` (m,) give the node
    of each unknown and equality row; ``n_in`` inequality rows; ProxSuite's settings
    ``eps_abs``, ``mu_eq``, ``max_iter``; ``scope``: the model's digest, for the basis
    cache's refusals (:func:`~ffplanner.model.digest.model_digest`)."""

    var_node: np.ndarray
    row_node: np.ndarray
    n_in: int = 0
    eps_abs: float = 1e-9
    mu_eq: float = 1e-9
    max_iter: int = 1000
    scope: bytes = b""


#: backend name → constructor for a :class:`QPStructure`
REGISTRY: dict[str, Callable[[QPStructure], QPBackend]] = {
    "basis": lambda s: BasisQP(s.var_node, s.row_node, scope=s.scope),
    "nullspace": lambda s: BoundsQP(s.var_node, s.row_node, s.n_in, scope=s.scope),
    "kkt": lambda s: KKTQP(s.var_node, s.row_node),
    "proxsuite": lambda s: ProxSuiteQP(
        len(s.var_node), len(s.row_node), s.n_in, s.eps_abs, s.mu_eq, s.max_iter
    ),
}


def resolve(name: str, n_in: int) -> str:
    """The backend ``name`` stands for (``auto``: ``nullspace`` with inequality rows,
    ``basis`` without)."""
    if name == "auto":
        return "nullspace" if n_in else "basis"
    return name


def make_backend(name: str, structure: QPStructure) -> QPBackend:
    """A new backend object ``name`` (see :data:`REGISTRY`) for ``structure``."""
    return REGISTRY[resolve(name, structure.n_in)](structure)
