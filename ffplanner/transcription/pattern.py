"""Fixed sparsity patterns: assembled once from named blocks, values filled per evaluation."""

from __future__ import annotations

import copy

import numpy as np
import scipy.sparse as sp


class Pattern:
    """A fixed sparsity pattern assembled from blocks of ``(rows, cols)``.

    ``add`` the blocks, ``finalize`` once; then each evaluation writes the values of a
    block at ``values[slices[name]]`` (in the order the block was added) and
    :meth:`matrix` gives the CSC matrix. Building the pattern once keeps every
    evaluation a scatter into preallocated arrays.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self.slices: dict[str, slice] = {}
        self.nnz = 0

    def add(self, name: str, rows: np.ndarray, cols: np.ndarray) -> None:
        """Append block ``name``: the entries ``(rows, cols)`` broadcast together."""
        rows, cols = np.broadcast_arrays(rows, cols)
        self._rows.append(rows.ravel())
        self._cols.append(cols.ravel())
        self.slices[name] = slice(self.nnz, self.nnz + rows.size)
        self.nnz += rows.size

    def finalize(self) -> None:
        """Fix the pattern (raises on duplicate entries) and allocate :attr:`data`."""
        rows = np.concatenate(self._rows).astype(np.int64) if self._rows else np.zeros(0, np.int64)
        cols = np.concatenate(self._cols).astype(np.int64) if self._cols else np.zeros(0, np.int64)
        key = cols * self.shape[0] + rows
        self.order = np.argsort(key, kind="stable")
        if np.any(np.diff(key[self.order]) == 0):
            raise RuntimeError("duplicate entries in a sparsity pattern")
        self.indices = rows[self.order].astype(np.int32)
        counts = np.bincount(cols, minlength=self.shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.rows, self.cols = rows, cols
        self.data = np.zeros(self.nnz)
        self._template = sp.csc_matrix((self.data[self.order], self.indices, self.indptr), shape=self.shape)
        self._template.has_canonical_format = True

    def matrix(self, values: np.ndarray | None = None) -> sp.csc_matrix:
        """The CSC matrix of ``values`` (block order; default :attr:`data`), sorted and
        without duplicates by construction."""
        v = self.data if values is None else values
        if len(v) != self.nnz:
            raise ValueError(f"expected {self.nnz} values of the pattern, got {len(v)}")
        # a shallow copy of the checked matrix with new values: the constructor's format
        # checks cost 7x as much (28 µs against 4 µs per call, 9 calls per SQP solve)
        M = copy.copy(self._template)
        M.data = v[self.order]
        return M
