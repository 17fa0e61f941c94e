"""The basis QP's reduction (``Z``, ``Hr``) by numpy, or with its step in compiled code
(``ffplanner/native/basis.cpp``), for :class:`ffplanner.solvers.qp_basis.BasisQP`: the
compiled path when its band LU came from the compiled kernel
(:class:`ffplanner.solvers.band_lu.BandLU` with extents) and no inertia correction is
asked for.

The arithmetic is the Python path's (``BasisQP._solve_basis``): ``Z``, ``Hr = Zᵀ H Z``,
the reduced solve (retried with ``δ ZᵀZ`` when singular), the multipliers, the residual
check with one step of iterative refinement. On the serial task's QPs at N = 100 the
Python path made about 40 numpy and SciPy calls per QP after the LU, whose overhead
exceeded the arithmetic (docs/performance.md); the results agree to rounding
(``tests/test_band_lu.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ffplanner import native
from ffplanner.solvers.band_lu import BandLU
from ffplanner.solvers.basis_cache import Basis
from ffplanner.solvers.pattern_cache import PatternCache


@dataclass(frozen=True)
class Reduced:
    """``Z`` (n, r), ``Hr`` (r, r) and ``A_B⁻¹ b`` (m, in the band order)."""

    Z: np.ndarray
    Hr: np.ndarray
    xb: np.ndarray


@dataclass(frozen=True)
class Stepped:
    """The step ``d`` (n,), the multipliers ``y`` (m,), the KKT residual and its scale."""

    d: np.ndarray
    y: np.ndarray
    residual: float
    scale: float


#: int64 copies of a pattern's ``indptr`` and ``indices`` (SciPy keeps int32)
Int64Pattern = tuple[np.ndarray, np.ndarray]


def index_cache() -> PatternCache[Int64Pattern]:
    """A cache of the int64 index arrays the compiled calls take, made once per pattern."""
    return PatternCache(lambda M: (M.indptr.astype(np.int64), M.indices.astype(np.int64)))


def _factors(lu: BandLU, flip: bool) -> tuple:
    """The factor arguments of the compiled calls: LAPACK's band storage, the half-bands,
    the pivots, the extents and whether the transpose of ``A_B`` was factorized."""
    return lu.lub, lu.kl, lu.ku, lu.piv, lu.ext, flip


def _f64(v: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(v, dtype=np.float64)


def reduce(
    lu: BandLU,
    flip: bool,
    basis: Basis,
    A: sp.csc_matrix,
    b: np.ndarray,
    H: sp.csc_matrix,
    rows: np.ndarray,
    h_index: PatternCache[Int64Pattern],
) -> Reduced:
    """The reduction of the QP with ``A``'s values, ``b`` and ``H`` on the factors ``lu``
    of ``A_B`` (of ``A_Bᵀ`` with ``flip``)."""
    assert lu.ext is not None
    n, m, r = A.shape[1], A.shape[0], len(basis.free)
    Z = np.empty((n, r))
    Hr = np.empty((r, r))
    xb = np.empty(m)
    hp, hi = h_index.get(H)
    native.basis_reduce(
        *_factors(lu, flip),
        _f64(A.data),
        basis.sel_f,
        basis.pos_f,
        _f64(b),
        rows,
        basis.cols,
        basis.free,
        hp,
        hi,
        _f64(H.data),
        xb,
        Z,
        Hr,
    )
    return Reduced(Z, Hr, xb)


def reduce_python(
    solve_b: Callable[[np.ndarray], np.ndarray],
    basis: Basis,
    A: sp.csc_matrix,
    b: np.ndarray,
    H: sp.csc_matrix,
    rows: np.ndarray,
) -> Reduced:
    """The reduction by numpy on any factors of ``A_B`` (``solve_b``: ``v ↦ A_B⁻¹ v``)."""
    n, m, r = A.shape[1], A.shape[0], len(basis.free)
    # d = d_p + Z w;  Z = [−A_B⁻¹ A_F; I], d_p = [A_B⁻¹ b; 0]: r + 1 right-hand sides
    rhs = np.zeros((m, r + 1), order="F")
    rhs[:, 0] = b[rows]
    rhs.ravel(order="F")[basis.pos_f] = A.data[basis.sel_f]
    X = solve_b(rhs)
    Z = np.zeros((n, r))
    Z[basis.cols] = X[:, 1:]
    Z *= -1.0
    Z[basis.free, np.arange(r)] = 1.0
    Hr = Z.T @ (H @ Z)
    return Reduced(Z, 0.5 * (Hr + Hr.T), X[:, 0])


def step(
    lu: BandLU,
    flip: bool,
    Z: np.ndarray,
    Hr: np.ndarray,
    H: sp.csc_matrix,
    A: sp.csc_matrix,
    g: np.ndarray,
    b: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    xb: np.ndarray | None,
    h_index: PatternCache[Int64Pattern],
    a_index: PatternCache[Int64Pattern],
) -> Stepped | None:
    """The step and multipliers from the reduction ``Z``, ``Hr`` (``xb``: ``A_B⁻¹ b``
    when known); ``None`` when the reduced system stays singular."""
    assert lu.ext is not None
    n, m = A.shape[1], A.shape[0]
    d = np.empty(n)
    y = np.empty(m)
    err = np.empty(2)
    hp, hi = h_index.get(H)
    ap, ai = a_index.get(A)
    status = native.basis_apply(
        *_factors(lu, flip),
        Z,
        Hr,
        hp,
        hi,
        _f64(H.data),
        ap,
        ai,
        _f64(A.data),
        _f64(g),
        _f64(b),
        rows,
        cols,
        np.zeros(0) if xb is None else xb,
        d,
        y,
        err,
    )
    if status != 0:
        return None
    return Stepped(d, y, float(err[0]), float(err[1]))
