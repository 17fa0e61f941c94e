"""The scaled violation of the SQP's acceptable termination, and ``H + δ I`` on a fixed
pattern.

The plain tests of :mod:`ffplanner.solvers.sqp` are absolute (``‖c‖∞ ≤ 1e-10``); on stiff,
ill-conditioned problems the iterates can stall above them at the noise floor of the
terms that make up each row (a dynamics row sums inertial, elastic and actuator torques
of 100 N m; its evaluation and the linear algebra leave errors that grow with those,
not with 1). The measure here divides by the size of the terms:
``max_i |c_i| / s_i``, ``s_i = max(1, Σ_j |∂c_i/∂x_j| |x_j|)`` (the linearization's terms
at ``x``: ``M q̈``, ``A u``, ``D v`` … of a dynamics row; the configuration columns count
``|x_j| = 1`` on a Lie group, where ``x`` stores no angle).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from ffplanner.solvers.pattern_cache import PatternCache


class Scales:
    """The scaled violation for one NLP (its layout is read once).

    Args:
        nlp: the transcribed problem (:class:`ffplanner.transcription.nlp.NLP`): ``n``,
            ``n_store`` and, when they differ (a Lie group), ``N``, ``nq``, ``nv``,
            ``nx``, ``nxs`` for the tangent layout.
    """

    def __init__(self, nlp) -> None:
        self.n = nlp.n
        self._transposes = PatternCache(
            lambda J: sp.csr_matrix((J.data, J.indices, J.indptr), shape=J.shape[::-1])
        )
        self.euclidean = nlp.n == nlp.n_store
        if not self.euclidean:
            self.N, self.nq, self.nv = nlp.N, nlp.nq, nlp.nv
            self.nx, self.nxs = nlp.nx, nlp.nxs

    def magnitudes(self, x: np.ndarray) -> np.ndarray:
        """``|x|`` in the tangent layout (length ``n``; configurations count 1 on a Lie
        group)."""
        if self.euclidean:
            return np.abs(x)
        X = np.asarray(x).reshape(self.N, self.nxs)
        T = np.ones((self.N, self.nx))
        T[:, self.nv :] = np.abs(X[:, self.nq :])
        return T.ravel()

    def row_scales(self, x: np.ndarray, J: sp.spmatrix) -> np.ndarray:
        """``s_i = max(1, Σ_j |∂c_i/∂x_j| |x_j|)`` per equality row, in the rows' units."""
        mags = self.magnitudes(x)
        if not _is_csc(J):
            return np.maximum(1.0, abs(J) @ mags)
        # J's own pattern with |values|: ``abs(J)`` would run the constructor's checks
        return np.maximum(1.0, _with_data(J, np.abs(J.data)) @ mags)

    def transposed_product(self, J: sp.spmatrix, y: np.ndarray) -> np.ndarray:
        """``Jᵀ y`` (n,). A CSC ``J``'s arrays are those of ``Jᵀ`` in CSR: a checked CSR
        matrix made once per pattern, shallow-copied with ``J``'s values, multiplies
        without the constructor's checks (``J.T @ y`` makes a new one: 62 µs against
        17 µs on the serial task at N = 100). Each column's sum runs over its entries in
        their stored order, from zero."""
        if not _is_csc(J):
            return J.T @ y
        return _with_data(self._transposes.get(J), J.data) @ y

    def violation(self, x: np.ndarray, c: np.ndarray, J: sp.spmatrix, bound_violation: float = 0.0) -> float:
        """``max_i |c_i| / s_i`` (and the bound violation, absolute), dimensionless."""
        if len(c) == 0:
            return float(bound_violation)
        return max(float(np.max(np.abs(c) / self.row_scales(x, J))), float(bound_violation))


def _is_csc(M) -> bool:
    return sp.issparse(M) and M.format == "csc"


def _with_data(M: sp.spmatrix, data: np.ndarray) -> sp.spmatrix:
    """``M``'s pattern (checked when ``M`` was made, shared) with the values ``data``."""
    out = copy.copy(M)
    out.data = data
    return out


class Once:
    """``test(*args)`` evaluated at the first call and remembered (a test that only some
    branches of an iteration read)."""

    def __init__(self, test: Callable[..., bool], *args) -> None:
        self._test, self._args = test, args
        self._value: bool | None = None

    def __call__(self) -> bool:
        if self._value is None:
            self._value = bool(self._test(*self._args))
        return self._value


def with_diagonal(H: sp.spmatrix, delta: float) -> sp.csc_matrix:
    """``H + δ I`` as CSC whose pattern always holds the whole diagonal (also for
    ``δ = 0``), so that a QP backend caching the pattern sees one pattern for every δ."""
    H = sp.coo_matrix(H)
    n = H.shape[0]
    idx = np.arange(n)
    M = sp.csc_matrix(
        (
            np.concatenate([H.data, np.full(n, float(delta))]),
            (np.concatenate([H.row, idx]), np.concatenate([H.col, idx])),
        ),
        shape=H.shape,
    )
    M.sum_duplicates()
    return M


def stuck(recent: list[tuple[float, float]], window: int, short: float) -> bool:
    """Whether the last ``window`` of ``recent`` (KKT error, step length) pairs were all
    steps of ``short`` or less and the KKT error has not halved over them."""
    if len(recent) <= window:
        return False
    last = recent[-window:]
    return all(s <= short for _, s in last) and last[-1][0] > 0.5 * recent[-window - 1][0]
