"""Arrays derived from a sparse matrix's pattern, made once per pattern.

The SQP's matrices (the constraint Jacobian, the Hessian) are new CSC objects every
iteration but share their pattern's index arrays (``transcription.pattern.Pattern``):
a cache checks those arrays by identity first, then by value, and derives anew only
when the pattern really changed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
import scipy.sparse as sp

_T = TypeVar("_T")


class PatternCache(Generic[_T]):
    """``derive(M)`` for the pattern of the CSC matrices ``M`` passed to :meth:`get`."""

    def __init__(self, derive: Callable[[sp.csc_matrix], _T]) -> None:
        self._derive = derive
        self._entry: tuple[np.ndarray, np.ndarray, _T] | None = None  # indptr, indices, value

    def get(self, M: sp.csc_matrix) -> _T:
        """The derived value for ``M``'s pattern (``indptr``, ``indices``)."""
        e = self._entry
        if e is not None and M.indptr is e[0] and M.indices is e[1]:
            return e[2]
        if e is not None and np.array_equal(M.indptr, e[0]) and np.array_equal(M.indices, e[1]):
            value = e[2]
        else:
            value = self._derive(M)
        self._entry = (M.indptr, M.indices, value)
        return value
