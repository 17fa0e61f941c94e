"""Band LU factorizations of the QP backends: LAPACK's ``gbtrf`` / ``gbtrs``, or the
compiled kernel of :mod:`ffplanner.native` on the narrow bands where it is faster.

On a band narrower than LAPACK's block size (a lower half-band under 32) ``gbtrf`` runs
its unblocked code, which calls the BLAS four times per column; on the serial task's
basis (1892 unknowns, half-bands 16 / 22) those calls cost more than the arithmetic.
The compiled kernel is the same algorithm (the same pivots, factors equal to rounding,
``tests/test_band_lu.py``) without them, and it skips the zeros inside the band, which
the QPs' bases keep in their factors too: there it is 2.7 times faster, its solves 2 to
3 times (docs/performance.md). On wide bands LAPACK's blocked code wins when the factors
fill the band, so :class:`BandFactorizer` watches the fill.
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
#: kernel always factorizes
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


#: the compiled kernel keeps factorizing a band of half-band ``kl >= BLOCKED`` while the
#: work of its last factorization, as a fraction of the full band's (the extents of the
#: factors' columns against ``kl`` and ``kl + ku``), is under this: LAPACK's blocked code
#: ran 2.4 times faster than the kernel on dense bands (half-bands 133 / 160), the kernel
#: 4 times faster on the flexible link's bases, whose factors fill a quarter of the band
WORK_FRACTION = 0.4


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

    def work_fraction(self) -> float:
        """The compiled factors' extents as a fraction of the full band's: the mean
        number of L multipliers over ``kl`` times the mean U column over ``kl + ku``
        (1 for LAPACK's factors, which fill the band)."""
        if self.ext is None:
            return 1.0
        n = self.lub.shape[1]
        e = self.ext.reshape(n, 2)
        lower = float(e[:, 0].mean()) / max(self.kl, 1)
        upper = float((np.arange(n) - e[:, 1]).mean()) / max(self.kl + self.ku, 1)
        return lower * upper


class BandFactorizer:
    """LU factorizations of band matrices of one pattern, by the faster kernel.

    Narrow bands (``kl < BLOCKED``) always go to the compiled kernel; wider ones go to it
    first and stay while its factors stay sparse (:data:`WORK_FRACTION`), else to
    LAPACK's blocked ``gbtrf``. Without the extension, or with ``compiled=False``,
    always LAPACK; with ``wide=False`` the wide bands always go to LAPACK.
    """

    def __init__(self, kl: int, ku: int, compiled: bool = True, wide: bool = True) -> None:
        self.kl, self.ku = kl, ku
        self.compiled = compiled and native.available() and (wide or kl < BLOCKED)

    def factor(self, ab: np.ndarray) -> BandLU | None:
        """The LU of the band matrix in ``ab`` (LAPACK's band storage, ``2 kl + ku + 1``
        rows, Fortran order; overwritten), or ``None`` when it is singular."""
        kl, ku = self.kl, self.ku
        if self.compiled:
            n = ab.shape[1]
            piv = np.empty(n, dtype=np.int64)
            ext = np.empty(2 * n, dtype=np.int64)
            if native.band_lu(ab, kl, ku, piv, ext) != 0:
                return None
            lu = BandLU(ab, piv, kl, ku, ext)
            if kl >= BLOCKED:
                self.compiled = lu.work_fraction() < WORK_FRACTION
            return lu
        with band_threads(kl, ku):
            lub, piv, info = sla.lapack.dgbtrf(ab, kl, ku, overwrite_ab=True)
        if info != 0:
            return None
        return BandLU(lub, piv, kl, ku)
