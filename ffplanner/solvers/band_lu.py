"""Band LU factorizations of the QP backends: LAPACK's ``gbtrf`` / ``gbtrs``, or the
compiled kernel of :mod:`ffplanner.native` on the narrow bands where it is faster.

On a band narrower than LAPACK's block size (a lower half-band under 32) ``gbtrf`` runs
its unblocked code, which calls the BLAS four times per column; on the serial task's
basis (1892 unknowns, half-bands 16 / 22) those calls cost more than the arithmetic.
The compiled kernel is the same algorithm (the same pivots, factors equal to rounding,
``tests/test_band_lu.py``) without them: 2.6 times faster there, and its solve of one
right-hand side 1.5 to 1.8 times faster (docs/performance.md). Wider bands, and
several right-hand sides at once, stay with LAPACK, whose blocked code and multi-column
solves win there.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffplanner import native
from ffplanner.solvers.threads import one_blas_thread

#: a solve of one right-hand side vector or matrix
Solve = Callable[[np.ndarray], np.ndarray]

#: half-bands from which LAPACK's band LU runs blocked, on BLAS-3 kernels that OpenBLAS
#: threads (NB = 32 in the reference LAPACK that OpenBLAS builds); below it the compiled
#: kernel factorizes
BLOCKED = 32


def band_threads(kl: int, ku: int) -> AbstractContextManager:
    """A context for LAPACK band LUs and solves: the BLAS on one thread when the band is
    wide enough for the blocked code. OpenBLAS's threads on a shared machine made the
    blocked band LU ten times slower (docs/qp-basis.md), and the band LU's panels are
    too narrow to gain from a second thread. (The SQP runs on one BLAS thread anyway,
    :mod:`ffplanner.solvers.threads`; this covers backends called on their own.)"""
    if max(kl, ku) < BLOCKED:
        return nullcontext()
    return one_blas_thread()


def compiled(kl: int) -> bool:
    """Whether a band with lower half-band ``kl`` is factorized by the compiled kernel."""
    return native.available() and kl < BLOCKED


@dataclass(frozen=True)
class BandLU:
    """The LU factors of a band matrix (LAPACK's storage and 0-based pivots).

    Attributes:
        lub: the factors, shape ``(2 kl + ku + 1, n)``, Fortran order.
        piv: the pivot rows, int (n,).
        kl, ku: the half-bands of the factorized matrix.
        ext: the columns' nonzero extents of the compiled kernel's factors (its solves
            skip the zeros of the band); ``None`` for LAPACK's.
    """

    lub: np.ndarray
    piv: np.ndarray
    kl: int
    ku: int
    ext: np.ndarray | None = None

    def solve(self, rhs: np.ndarray, trans: bool = False) -> np.ndarray:
        """``A⁻¹ rhs`` (``A⁻ᵀ rhs`` with ``trans``) for ``rhs`` of shape (n,) or (n, k);
        ``rhs`` may be overwritten."""
        kl, ku = self.kl, self.ku
        if self.ext is not None:
            x = np.array(rhs, dtype=float, order="F").reshape(len(rhs), -1, order="F")
            native.band_solve(self.lub, kl, ku, self.piv, self.ext, x, trans)
            return x.reshape(rhs.shape, order="F")
        with band_threads(kl, ku):
            return sla.lapack.dgbtrs(self.lub, kl, ku, rhs, self.piv, trans=int(trans), overwrite_b=True)[0]

    def solver(self, flip: bool = False) -> tuple[Solve, Solve]:
        """``(solve, solve_transposed)`` of the matrix whose transpose was factorized
        (``flip``) or of the factorized matrix itself."""
        return (lambda v: self.solve(v, flip)), (lambda v: self.solve(v, not flip))


def factor(ab: np.ndarray, kl: int, ku: int) -> BandLU | None:
    """The LU of the band matrix in ``ab`` (LAPACK's band storage, ``2 kl + ku + 1`` rows,
    Fortran order; overwritten), or ``None`` when it is singular."""
    if compiled(kl):
        n = ab.shape[1]
        piv = np.empty(n, dtype=np.int64)
        ext = np.empty(2 * n, dtype=np.int64)
        if native.band_lu(ab, kl, ku, piv, ext) != 0:
            return None
        return BandLU(ab, piv, kl, ku, ext)
    with band_threads(kl, ku):
        lub, piv, info = sla.lapack.dgbtrf(ab, kl, ku, overwrite_ab=True)
    if info != 0:
        return None
    return BandLU(lub, piv, kl, ku)
