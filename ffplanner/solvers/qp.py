"""QP subproblem solvers for the SQP, behind one small interface.

``min ½ dᵀ H d + gᵀ d  s.t.  A d = b,  l ≤ C d ≤ u``; multipliers in ProxSuite's
convention (``H d + g + Aᵀ y + Cᵀ z = 0``).

- :class:`ProxSuiteQP`: ProxSuite's sparse backend, one object initialized once and
  updated in place (same sparsity); handles inequality rows.
- :class:`KKTQP`: equality-only QPs by an LU of the KKT matrix, ordered node by node
  so it is banded (LAPACK band LU; SuperLU as fallback) and its cost linear in the horizon.
- :class:`ffplanner.solvers.qp_basis.BasisQP`: equality-only QPs by a null-space method on a
  basis of the equality Jacobian (half the band, half the size: the default).
- :class:`ffplanner.solvers.qp_bounds.BoundsQP`: with inequality rows (the default there).

The reduced Hessians of this problem class are nearly flat, which ProxSuite's proximal
iterations do not handle (docs/solver.md, "Why not ProxSuite"); the KKT and basis solves
are exact to rounding. ``backend="auto"`` takes the basis solve when the problem has no
inequality rows and :class:`~ffplanner.solvers.qp_bounds.BoundsQP` otherwise
(:mod:`ffplanner.solvers.backends`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import proxsuite
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ffplanner.solvers import band_lu

#: the backend names (built by :mod:`ffplanner.solvers.backends`)
BACKENDS = ("auto", "proxsuite", "kkt", "basis", "nullspace")

_log = logging.getLogger(__name__)

#: half-band (``max(kl, ku)``) of ``A`` above which the basis QP gets one try: a basis
#: that fails its residual check there is not picked again, since each pick costs a KKT
#: LU of that width too (the flexible hub: three failed picks per level made its QPs
#: 2.5 times slower). Where it holds it halves the QP against the KKT band LU
#: (docs/qp-basis.md)
BASIS_BAND_WIDE = 48

#: the largest LAPACK band storage ``(2 kl + ku + 1) × size`` [bytes] factorized by
#: ``gbtrf``; larger matrices (many DOF per node at long horizons) go to SuperLU, whose
#: fill stays inside the band too but needs no band storage
BAND_BYTES = 256 * 2**20


def band_fits(kl: int, ku: int, size: int) -> bool:
    """Whether a ``size``-square band matrix with half-bands ``kl``, ``ku`` goes to
    LAPACK's band LU. On one thread it beats SuperLU on these matrices at every band
    measured (half-bands 16 … 233, docs/qp-basis.md), so only its storage limits it."""
    return (2 * kl + ku + 1) * size * 8 <= BAND_BYTES


class QPBackend(Protocol):
    """What the SQP needs from a QP backend: one ``solve`` per iterate, the Hessian's and
    the Jacobians' patterns fixed for the backend object's life."""

    def solve(
        self,
        H: sp.spmatrix,
        g: np.ndarray,
        A: sp.spmatrix,
        b: np.ndarray,
        C: sp.spmatrix | None = None,
        lo: np.ndarray | None = None,
        up: np.ndarray | None = None,
        eps_abs: float | None = None,
        inertia_correction: bool = False,
        inertia_tol: float = 0.0,
    ) -> QPSolution:
        """The step ``d`` and multipliers; ``eps_abs`` overrides the backend's tolerance;
        with ``inertia_correction`` a backend that can tell the inertia of the reduced
        Hessian makes it positive definite and reports the shift ``δ``
        (``inertia_tol``: relative curvatures above ``−inertia_tol`` count as flat)."""
        ...


@dataclass
class QPSolution:
    """A QP's step ``d``, multipliers ``y`` (equalities) and ``z`` (inequality rows).

    Attributes:
        status: ``"solved"``, ``"max_iter"``, ``"infeasible"`` or ``"failed"``.
        regularization: the ``δ`` of ``H + δ I`` that the QP actually solved with (the
            inertia correction; 0 without one).
        curvature_checked: the backend made sure the reduced Hessian ``Zᵀ (H + δ I) Z`` is
            positive definite (asked for with ``inertia_correction=True``); ``False`` when
            it cannot tell (the KKT LU and ProxSuite do not expose the inertia).
    """

    d: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: str
    iterations: int
    time_s: float
    regularization: float = 0.0
    curvature_checked: bool = False


class ProxSuiteQP:
    """ProxSuite sparse QP reused across SQP iterations (settings fixed before ``init``)."""

    def __init__(
        self, n: int, n_eq: int, n_in: int, eps_abs: float = 1e-9, mu_eq: float = 1e-9, max_iter: int = 1000
    ) -> None:
        self.qp = proxsuite.proxqp.sparse.QP(n, n_eq, n_in)
        s = self.qp.settings
        s.eps_abs = eps_abs
        s.eps_rel = 0.0
        s.default_mu_eq = mu_eq
        s.max_iter = max_iter
        s.verbose = False
        s.eps_primal_inf = 1e-12
        s.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
        self.n_in = n_in
        self._initialized = False

    def solve(
        self,
        H,
        g,
        A,
        b,
        C=None,
        lo=None,
        up=None,
        eps_abs=None,
        inertia_correction: bool = False,
        inertia_tol: float = 0.0,
    ) -> QPSolution:
        """One QP (``inertia_correction`` is not available here: the inertia is unknown)."""
        t0 = time.perf_counter()
        if self.n_in == 0:
            C = lo = up = None
        if not self._initialized:
            self.qp.init(H, g, A, b, C, lo, up, compute_preconditioner=False)
            self._initialized = True
        else:
            self.qp.update(H=H, g=g, A=A, b=b, C=C, l=lo, u=up, update_preconditioner=False)
        if eps_abs is not None:
            self.qp.settings.eps_abs = eps_abs
        self.qp.solve()
        r = self.qp.results
        out = proxsuite.proxqp.QPSolverOutput
        st = r.info.status
        status = {
            out.PROXQP_SOLVED: "solved",
            out.PROXQP_MAX_ITER_REACHED: "max_iter",
            out.PROXQP_PRIMAL_INFEASIBLE: "infeasible",
        }.get(st, "failed")
        d = np.asarray(r.x).copy()
        if not np.all(np.isfinite(d)):
            status = "failed"
        return QPSolution(
            d,
            np.asarray(r.y).copy(),
            np.asarray(r.z).copy() if self.n_in else np.zeros(0),
            status,
            int(r.info.iter),
            time.perf_counter() - t0,
        )


class KKTQP:
    """Equality-constrained QP by one LU factorization of ``[[H, Aᵀ], [A, 0]]``.

    Args:
        var_node: node index of each variable (n,); row_node: node of each equality row.
            Sorting the KKT unknowns by node makes the matrix banded.
        banded: factorize the banded matrix with LAPACK's ``gbtrf`` (partial pivoting,
            cost linear in the horizon); ``False`` uses SuperLU on the permuted sparse
            matrix instead, as do bands whose storage exceeds :data:`BAND_BYTES`.

    The sparsity patterns of ``H`` and ``A`` are fixed across SQP iterations: the map
    from their value arrays into the band storage is built once (and rebuilt if a
    pattern ever changes).
    """

    def __init__(self, var_node: np.ndarray, row_node: np.ndarray, banded: bool = True) -> None:
        n, m = len(var_node), len(row_node)
        key = np.concatenate([var_node * 2, row_node * 2 + 1]).astype(np.int64)
        self.perm = np.argsort(key, kind="stable")
        self.inv = np.empty_like(self.perm)
        self.inv[self.perm] = np.arange(n + m)
        self.n, self.m = n, m
        self.banded = banded
        self.refine_tol = 1e-14
        self._sig: tuple | None = None
        self._solve_p = None
        self._data: np.ndarray | None = None  # the matrix values _solve_p factorizes

    # ------------------------------------------------------------ structure
    def _structure(self, H: sp.csc_matrix, A: sp.csc_matrix) -> None:
        """Band width and the scatter map ``[H.data, A.data, A.data] -> band storage``."""
        n = self.n
        hr = H.indices.astype(np.int64)
        hc = np.repeat(np.arange(n), np.diff(H.indptr))
        ar = A.indices.astype(np.int64) + n  # rows of A in the KKT
        ac = np.repeat(np.arange(n), np.diff(A.indptr))
        rows = self.inv[np.concatenate([hr, ar, ac])]
        cols = self.inv[np.concatenate([hc, ac, ar])]
        size = n + self.m
        d = rows - cols
        kl = int(max(d.max(initial=0), 0))
        ku = int(max(-d.min(initial=0), 0))
        self.kl, self.ku = kl, ku
        # wide KKT bands stay with LAPACK: the compiled kernel's rounding there flipped the
        # 7-link chain's 797-node solve with rho_inf = 1 from converged to a failed line
        # search (the KKT LU picks the basis, so its rounding steers the whole SQP); the
        # basis QPs on wide bands keep the kernel (the flexible link, docs/performance.md)
        self._lu = band_lu.BandFactorizer(kl, ku, wide=False)
        self.ldab = 2 * kl + ku + 1
        self.use_band = self.banded and band_fits(kl, ku, size)
        if self.use_band:
            # band storage in Fortran order (what LAPACK takes without a copy):
            # K[i, j] lives at ab[kl + ku + i - j, j]
            self.pos = cols * self.ldab + (kl + ku + rows - cols)
            self.ab = np.zeros((self.ldab, size), order="F")
        else:
            self.rows_p, self.cols_p = rows, cols
        self._sig = (H.indptr.copy(), H.indices.copy(), A.indptr.copy(), A.indices.copy())
        self._solve_p = self._data = None  # a factorization in the old pattern's storage
        _log.debug(
            "KKT %d x %d: band kl=%d ku=%d, %s",
            size,
            size,
            kl,
            ku,
            "LAPACK gbtrf" if self.use_band else "SuperLU",
        )

    def _same_pattern(self, H: sp.csc_matrix, A: sp.csc_matrix) -> bool:
        if self._sig is None:
            return False
        hp, hi, ap, ai = self._sig
        return (
            np.array_equal(hp, H.indptr)
            and np.array_equal(hi, H.indices)
            and np.array_equal(ap, A.indptr)
            and np.array_equal(ai, A.indices)
        )

    # ---------------------------------------------------------------- solve
    def solve(
        self,
        H,
        g,
        A,
        b,
        C=None,
        lo=None,
        up=None,
        eps_abs=None,
        inertia_correction: bool = False,
        inertia_tol: float = 0.0,
    ) -> QPSolution:
        """The equality QP by one LU (``C``, ``lo``, ``up``, ``eps_abs`` ignored; the LU
        does not tell the inertia, so ``inertia_correction`` is left to the caller)."""
        t0 = time.perf_counter()
        H = canonical_csc(H)
        A = canonical_csc(A)
        if not self._same_pattern(H, A):
            self._structure(H, A)
        rhs = np.concatenate([-g, b])
        p = self.perm
        data = np.concatenate([H.data, A.data, A.data])
        # a singular KKT matrix (a direction of zero curvature in the null space of A)
        # is retried with a small primal regularization δ I, as interior-point codes do
        attempts = 0
        solve_p = None
        if self._data is not None and np.array_equal(data, self._data):  # set with _solve_p
            # the matrices of the last solve with another right-hand side (a second-order
            # correction, a strategy trial with the same model): its factorization holds
            solve_p = self._solve_p
        for delta in (0.0, 1e-10, 1e-8, 1e-6) if solve_p is None else ():
            attempts += 1
            solve_p = self._factor_band(data, delta) if self.use_band else self._factor_splu(data, delta)
            if solve_p is not None:
                break
        if solve_p is None:
            self._solve_p = self._data = None
            return QPSolution(
                np.zeros(self.n), np.zeros(self.m), np.zeros(0), "failed", attempts, time.perf_counter() - t0
            )
        self._solve_p, self._data = solve_p, data
        sol = np.empty_like(rhs)
        sol[p] = solve_p(rhs[p])
        # one step of iterative refinement when the residual (by sparse products) asks
        # for it; the band triangular solves are memory-bound, so skip a needless one
        d, y = sol[: self.n], sol[self.n :]
        res = np.concatenate([-g - H @ d - A.T @ y, b - A @ d])
        if np.max(np.abs(res), initial=0.0) > self.refine_tol * max(
            1.0, float(np.max(np.abs(rhs), initial=0.0))
        ):
            corr = np.empty_like(res)
            corr[p] = solve_p(res[p])
            sol += corr
        status = "solved" if np.all(np.isfinite(sol)) else "failed"
        return QPSolution(
            sol[: self.n], sol[self.n :], np.zeros(0), status, attempts, time.perf_counter() - t0
        )

    def apply_inverse(self, rhs: np.ndarray) -> np.ndarray:
        """``K⁻¹ rhs`` with the KKT matrix factorized by the last :meth:`solve`.

        Args:
            rhs: shape ``(n + m,)`` or ``(n + m, k)``, in the unknowns' order ``(d, y)``.
        """
        if self._solve_p is None:
            raise RuntimeError("KKTQP.apply_inverse before a successful solve")
        out = np.empty_like(rhs)
        out[self.perm] = self._solve_p(np.asarray(rhs[self.perm], order="F"))
        return out

    def _factor_band(self, data: np.ndarray, delta: float = 0.0):
        ab = self.ab
        ab.fill(0.0)
        flat = ab.ravel(order="F")  # a view: ab is Fortran-contiguous
        flat[self.pos] = data
        if delta:
            flat[self.inv[: self.n] * self.ldab + (self.kl + self.ku)] += delta
        lu = self._lu.factor(ab)
        if lu is None:
            return None
        return lu.solve  # (its callers pass fresh arrays, which it may overwrite)

    def _factor_splu(self, data: np.ndarray, delta: float = 0.0):
        size = self.n + self.m
        Kp = sp.csc_matrix((data, (self.rows_p, self.cols_p)), shape=(size, size))
        if delta:
            Kp = (Kp + sp.diags(np.where(self.perm < self.n, delta, 0.0))).tocsc()
        try:
            lu = spl.splu(Kp, permc_spec="NATURAL", diag_pivot_thresh=0.1, options={"SymmetricMode": False})
        except RuntimeError:
            return None
        return lu.solve


def canonical_csc(M) -> sp.csc_matrix:
    """``M`` as CSC with sorted, summed indices (a copy only when it is not already)."""
    M = M if sp.issparse(M) and M.format == "csc" else sp.csc_matrix(M)
    if not M.has_canonical_format:
        M = M.copy()
        M.sum_duplicates()
    return M
