"""The basis picks of :class:`ffplanner.solvers.qp_basis.BasisQP`, kept per equality
Jacobian pattern across solves (docs/qp-basis.md)."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class Basis:
    """A pick of free unknowns and the scatter maps of its ``A_B`` (band storage) and ``A_F``."""

    free: np.ndarray
    cols: np.ndarray  # the basic unknowns in band order
    kl: int  # the band of the stored matrix: A_B, or A_Bᵀ when ``transposed``
    ku: int
    transposed: bool
    sel_b: np.ndarray  # entries of A.data in A_B ...
    pos_b: np.ndarray  # ... and where they go in the band storage
    sel_f: np.ndarray  # entries of A.data in A_F ...
    pos_f: np.ndarray  # ... and where they go in the (m, r + 1) right-hand sides (Fortran order)

    @property
    def ldab(self) -> int:
        return 2 * self.kl + self.ku + 1


class BasisCache:
    """The bases picked for equality Jacobians, keyed by the Jacobian's sparsity pattern
    and the node of every unknown and row, shared by the solves of one process.

    The first QP of a solve otherwise picks its basis afresh (a band LU of ``Aᵀ`` and
    the scatter maps, a few times the cost of a later QP); re-solves of the same task, its
    warm starts and parameter studies have the same pattern. A cached pick is checked
    by the residuals of the solve like any other, and replaced when it fails there.

    A pattern on which no basis held (:meth:`refuse`) is remembered too: the SQP builds
    one QP backend per Hessian pattern, and the Gauss–Newton and exact models share the
    Jacobian, so the second one would otherwise try and fail the same picks again (on a
    stiff chain, where ``A_B`` is too ill-conditioned, each failed try costs a null-space
    pick and a discarded solve). A refusal only sends those QPs to the KKT LU. It is kept
    per pattern *and model* (the ``scope`` of :meth:`refuse`, :func:`ffplanner.model.digest.model_digest`):
    whether ``A_B`` is too ill-conditioned depends on the model's values, and another
    task with the same pattern must not inherit it (a 9-link chain with c = 9 N m/rad
    made a later one with c = 5 go to the KKT LU, where its SQP failed; alone it
    converges, docs/qp-basis.md).
    """

    def __init__(self, size: int = 32) -> None:
        self.size = size
        self._picks: OrderedDict[bytes, Basis] = OrderedDict()
        self._refused: OrderedDict[bytes, None] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0

    @staticmethod
    def key(var_node: np.ndarray, row_node: np.ndarray, A: sp.csc_matrix) -> bytes:
        h = hashlib.sha256()  # with the CPU's SHA extensions: half blake2b's time
        for arr in (var_node, row_node, A.indptr, A.indices):
            a = np.ascontiguousarray(arr)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.data)
        return h.digest()

    def get(self, key: bytes) -> Basis | None:
        with self._lock:
            b = self._picks.get(key)
            if b is not None:
                self._picks.move_to_end(key)
                self.hits += 1
            return b

    def _remember(self, table: OrderedDict, key: bytes, value) -> None:
        """``table[key] = value`` as the most recent entry, the oldest beyond ``size`` out
        (the caller holds the lock)."""
        table[key] = value
        table.move_to_end(key)
        while len(table) > self.size:
            table.popitem(last=False)

    def put(self, key: bytes, basis: Basis) -> None:
        with self._lock:
            self._remember(self._picks, key, basis)

    def discard(self, key: bytes) -> None:
        with self._lock:
            self._picks.pop(key, None)

    def refuse(self, key: bytes, scope: bytes = b"") -> None:
        """Remember that no basis holds for this pattern with the model ``scope`` (its
        QPs go to the KKT LU)."""
        with self._lock:
            self._picks.pop(key, None)
            self._remember(self._refused, key + scope, None)

    def refused(self, key: bytes, scope: bytes = b"") -> bool:
        with self._lock:
            return key + scope in self._refused

    def clear(self) -> None:
        with self._lock:
            self._picks.clear()
            self._refused.clear()
            self.hits = 0


#: the process-wide cache of :class:`~ffplanner.solvers.qp_basis.BasisQP`
#: (``BasisQP(..., cache=None)`` opts out)
BASIS_CACHE = BasisCache()
