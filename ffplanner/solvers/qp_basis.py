"""Equality-only QPs by a null-space method on a basis of the equality Jacobian.

``min ½ dᵀ H d + gᵀ d  s.t.  A d = b`` (ProxSuite's sign convention for the multipliers:
``H d + g + Aᵀ y = 0``).

Why: the servo constraints, the dynamics and the generalized-α recursion leave only
``r = n − m`` free directions (8 on the serial case at every N), so ``A`` is almost
square. Splitting the unknowns into ``m`` basic and ``r`` free ones,

1. ``A_B`` (the basic columns, rows and columns ordered node by node) is banded with
   about half the band of the KKT matrix and half its size: its LU costs about a
   quarter of the KKT LU (docs/qp-basis.md has the timings);
2. ``d = d_p + Z w`` with ``A_B d_p,B = b``, ``Z = [−A_B⁻¹ A_F; I]`` (``r + 1``
   right-hand sides of the same LU), and the reduced ``(Zᵀ H Z) w = −Zᵀ (g + H d_p)``,
   an ``r × r`` system;
3. ``A_Bᵀ y = −(H d + g)_B`` (the transposed LU) gives the multipliers.

Which ``r`` unknowns are free decides how well ``A_B`` is conditioned: the problem is
non-minimum-phase, and freeing the wrong ones (say, all at the first node) makes ``A_B``
an unstable forward simulation, exponentially ill-conditioned. The robust pick is
global: a QP is solved by the KKT LU (:class:`ffplanner.solvers.qp.KKTQP`), whose factorization
also projects ``r + 2`` random vectors onto ``null(A)``; a column-pivoted QR of that
basis picks the ``r`` unknowns along which the null space is best resolved.
Every solve checks its residuals and falls back to the KKT LU (and picks the free
unknowns again) when they are not at rounding level. Problems whose band storage
exceeds :data:`~ffplanner.solvers.qp.BAND_BYTES`, or with many free directions, stay
with the KKT LU throughout; on wide bands (many DOF per node, a half-band over
:data:`~ffplanner.solvers.qp.BASIS_BAND_WIDE`) a basis that fails once is not picked
again.

The first pick is cheap: a band LU with partial pivoting of ``Aᵀ`` (unknowns in node
order) takes as basic the unknowns it pivots on. On the serial case it frees the same
nodes as the null-space pick and gives ``A_B`` the same condition number (1.2e9, measured).
Cheaper still is no pick: the bases are kept per Jacobian pattern (:class:`BasisCache`),
so re-solves of a task, warm starts and parameter studies start from the last basis
that held for the same pattern (checked by the residuals like any other).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ffplanner.solvers import band_lu, basis_kernels
from ffplanner.solvers.band_lu import BandLU, band_threads
from ffplanner.solvers.basis_cache import BASIS_CACHE, Basis, BasisCache
from ffplanner.solvers.qp import BASIS_BAND_WIDE, KKTQP, QPSolution, band_fits, canonical_csc
from ffplanner.solvers.qp_reduced import inertia_shift, pivot_rows, solve_reduced

_log = logging.getLogger(__name__)


@dataclass
class _Reduction:
    """One basis solve's factorization of ``A_B``, ``Z`` and reduced Hessian ``Hr``, and
    the matrices they are for (the data of ``A`` and ``H``, the inertia setting): a later
    QP with the same matrices reuses them."""

    basis: Basis
    inertia: tuple[bool, float]
    a_data: np.ndarray
    h_shape: tuple[bytes, bytes]
    h_data: np.ndarray
    lu: BandLU  # of A_B, or of A_Bᵀ when the basis is transposed
    Z: np.ndarray
    Hr: np.ndarray
    H: sp.csc_matrix  # with the inertia shift δ I when one was needed
    delta: float


class BasisQP:
    """Null-space QP solver for equality-only QPs with few free directions.

    Args:
        var_node: node index of each variable (n,); row_node: node of each equality row (m,).
        max_free: largest ``r = n − m`` handled by the reduction; more free directions
            (a dense ``r × r`` reduced Hessian) go to the KKT LU.
        residual_tol: relative KKT residual above which a solve is redone by the KKT LU.
        seed: seed of the random vectors that span the null space.
        cache: where the first QP looks for a basis picked before for the same pattern
            (and where new picks go); ``None``: pick afresh.
        scope: the model's digest (:func:`~ffplanner.model.digest.model_digest`):
            a pattern refused for one model is not refused for another.
        compiled: use the compiled band LU and, on its factors, the compiled reduction and
            step (:mod:`ffplanner.solvers.basis_kernels`) when the extension is built.

    Attributes:
        free: indices of the free unknowns (``None`` until picked).
        kkt_solves, basis_solves: how many QPs each path solved (diagnostics);
            compiled_solves: how many of the basis solves ran in compiled code.
        cached_pick: the first QP took its basis from the cache.
    """

    def __init__(
        self,
        var_node: np.ndarray,
        row_node: np.ndarray,
        max_free: int = 128,
        residual_tol: float = 1e-10,
        seed: int = 0,
        cache: BasisCache | None = BASIS_CACHE,
        compiled: bool = True,
        scope: bytes = b"",
    ) -> None:
        self.var_node = np.asarray(var_node)
        self.row_node = np.asarray(row_node)
        self.n, self.m = len(var_node), len(row_node)
        self.r = self.n - self.m
        self.usable = 0 <= self.r <= max_free
        self.residual_tol = residual_tol
        self._seed = seed
        self.cache = cache
        self.scope = scope
        self.basis: Basis | None = None
        self._key: bytes | None = None
        self._sig: tuple | None = None
        self._ab: np.ndarray | None = None
        self._lu: band_lu.BandFactorizer | None = None
        self._h_index = basis_kernels.index_cache()  # int64 patterns for the compiled path
        self._a_index = basis_kernels.index_cache()
        self._last: _Reduction | None = None  # the last basis solve's factorization
        # the band order of the rows (by node) and each row's place in it
        self.rows = np.argsort(self.row_node, kind="stable")
        self._row_pos = np.empty(self.m, dtype=np.int64)
        self._row_pos[self.rows] = np.arange(self.m)
        self.compiled = compiled
        self.kkt_solves = 0
        self.basis_solves = 0
        self.compiled_solves = 0
        self.cached_pick = False
        self._bad_picks = 0
        self._wide = False  # a half-band over BASIS_BAND_WIDE: one pick only
        self._lu_tried = False

    # made when first needed: a solve whose basis comes from the cache and holds needs
    # neither (together 60 % of this object's set-up, 0.1 ms a solve on the serial task)
    @functools.cached_property
    def kkt(self) -> KKTQP:
        """The KKT LU: the fallback, and the pick's null-space probe."""
        return KKTQP(self.var_node, self.row_node)

    @functools.cached_property
    def rng(self) -> np.random.Generator:
        """The random probes of the null-space pick (seeded)."""
        return np.random.default_rng(self._seed)

    @property
    def free(self) -> np.ndarray | None:
        """Indices of the free unknowns of the current basis (``None``: none)."""
        return None if self.basis is None else self.basis.free

    # ----------------------------------------------------------------- solve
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
        """Solve the equality QP (``C``, ``lo``, ``up``, ``eps_abs`` are ignored: no bounds
        here, and the solve is direct). Returns the step ``d`` (n,) and ``y`` (m,).

        With ``inertia_correction`` the basis path makes the reduced Hessian positive
        definite: if ``Zᵀ H Z`` has a generalized eigenvalue ``μ ≤ 0`` against ``Zᵀ Z``
        (the reduced image of ``I``), the QP is solved with ``H + δ I``, ``δ = 2 |μ_min|``
        (the negative curvature mirrored), and ``δ`` is reported in
        :attr:`QPSolution.regularization`; curvatures above ``−inertia_tol`` times the
        largest one count as flat, not negative. The KKT path cannot tell the inertia
        (``curvature_checked`` stays ``False``)."""
        t0 = time.perf_counter()
        H = canonical_csc(H)
        A = canonical_csc(A)
        if self.usable and not self._lu_tried:
            # first QP: a basis picked before for this pattern, or the cheap pick
            # (partial pivoting on Aᵀ); either is checked by the solve itself
            self._lu_tried = True
            cached = None
            if self.cache is not None:
                self._key = self.cache.key(self.var_node, self.row_node, A)
                cached = self.cache.get(self._key)
                # no basis held for this pattern before: straight to the KKT LU
                self.usable = not self.cache.refused(self._key, self.scope)
            if self.usable and cached is not None:
                self._use(A, cached)
                self.cached_pick = True
            elif self.usable:
                free = self._free_by_lu(A)
                if free is not None:
                    self._build_basis(A, free)
        if self.usable and self.basis is not None and self._same_pattern(A):
            # an ill-conditioned A_B overflows Z: the residual check hands it to the KKT LU
            with np.errstate(over="ignore", invalid="ignore"):
                sol = self._solve_basis(H, g, A, b, inertia_correction, inertia_tol)
            if sol is not None:
                self.basis_solves += 1
                sol.time_s = time.perf_counter() - t0
                return sol
            self.basis = None  # the basis went bad: solve by KKT and pick again
            self._bad_picks += 1
            if self.cache is not None and self._key is not None:
                self.cache.discard(self._key)
        sol = self.kkt.solve(H, g, A, b)
        self.kkt_solves += 1
        if self.usable and self._bad_picks >= (1 if self._wide else 3):
            # no basis holds: this pattern stays with the KKT LU (in later solves too)
            self.usable = False
            if self.cache is not None and self._key is not None:
                self.cache.refuse(self._key, self.scope)
        if self.usable and sol.status == "solved":
            free = self._free_by_null_space(A)
            if free is not None:
                self._build_basis(A, free)
        sol.time_s = time.perf_counter() - t0
        return sol

    # ------------------------------------------------------------ the basis
    def _free_by_lu(self, A: sp.csc_matrix) -> np.ndarray | None:
        """Free unknowns by a band LU with partial pivoting of ``Aᵀ`` (unknowns in node
        order): the ``r`` rows it never takes as pivots. Cheap (one LU of the size of
        ``A_B``) but greedy; a bad choice is caught by the residual check of the solve."""
        n, m = self.n, self.m
        cols = np.argsort(self.var_node, kind="stable")
        col_pos = np.empty(n, dtype=np.int64)
        col_pos[cols] = np.arange(n)
        # Aᵀ[i, j] = A[j, i]: its row is the unknown, its column the equality row
        ti = col_pos[np.repeat(np.arange(n), np.diff(A.indptr))]
        tj = self._row_pos[A.indices]
        kl = int(max((ti - tj).max(initial=0), 0))
        ku = int(max((tj - ti).max(initial=0), 0))
        self._wide = max(kl, ku) > BASIS_BAND_WIDE
        if not band_fits(kl, ku, m):
            _log.debug("Aᵀ band kl=%d ku=%d too large: the KKT LU solves these QPs", kl, ku)
            self.usable = False
            return None
        if self.r == 0:
            return np.zeros(0, dtype=np.int64)
        ldab = 2 * kl + ku + 1
        ab = np.zeros((ldab, m), order="F")
        ab.ravel(order="F")[tj * ldab + (kl + ku + ti - tj)] = A.data
        with band_threads(kl, ku):
            _, piv, info = sla.lapack.dgbtrf(ab, kl, ku, m=n, overwrite_ab=True)
        if info != 0:
            return None
        order = list(range(n))
        for i, p in enumerate(piv[:m].tolist()):  # the row interchanges, in turn (0-based)
            order[i], order[p] = order[p], order[i]
        return np.sort(cols[np.array(order[m:], dtype=np.int64)])

    def _free_by_null_space(self, A: sp.csc_matrix) -> np.ndarray | None:
        """Free unknowns from a null-space basis projected by the last KKT factorization:
        the ``r`` unknowns along which ``null(A)`` is best resolved (pivoted QR)."""
        n, m, r = self.n, self.m, self.r
        if r == 0:
            return np.zeros(0, dtype=np.int64)
        E = np.zeros((n + m, r + 2))
        E[:n] = self.rng.standard_normal((n, r + 2))
        P = self.kkt.apply_inverse(E)[:n]  # K⁻¹ [e; 0] lies in null(A)
        U, S, _ = np.linalg.svd(P, full_matrices=False)
        # the columns are scaled by the inverse reduced curvatures (up to 1e15 apart):
        # judge the basis by A U = 0, which is scale-free, not by the singular values
        Ur = U[:, :r]
        a_norm = float(np.max(np.abs(A.data), initial=1.0))
        off = float(np.max(np.abs(A @ Ur), initial=0.0))
        if not (S[r - 1] > 0 and off <= 1e-9 * a_norm):
            self._bad_picks += 1
            _log.debug("null space not resolved (|A Z| = %.2e): staying with the KKT LU", off)
            return None
        return np.sort(pivot_rows(Ur))

    def _build_basis(self, A: sp.csc_matrix, free: np.ndarray) -> None:
        """Band structure of ``A_B`` and the scatter maps for ``free`` (into the cache too)."""
        n, m = self.n, self.m
        basic = np.setdiff1d(np.arange(n), free)
        cols = basic[np.argsort(self.var_node[basic], kind="stable")]  # band order of A_B's columns
        col_pos = np.full(n, -1, dtype=np.int64)
        col_pos[cols] = np.arange(m)
        col_of = np.repeat(np.arange(n), np.diff(A.indptr))
        i = self._row_pos[A.indices]
        j = col_pos[col_of]
        in_b = j >= 0
        diff = i[in_b] - j[in_b]
        kl = int(max(diff.max(initial=0), 0))
        ku = int(max(-diff.min(initial=0), 0))
        if not band_fits(kl, ku, m):
            _log.debug("basis band kl=%d ku=%d too large: the KKT LU solves these QPs", kl, ku)
            self.usable = False
            return
        # LAPACK's band LU with partial pivoting costs ~ m kl (kl + ku): factor A_Bᵀ when
        # its lower band is the narrower (the serial task: kl 23, ku 16, 28 % less)
        transposed = ku < kl
        if transposed:
            kl, ku, diff = ku, kl, -diff
        ldab = 2 * kl + ku + 1
        band_col = i[in_b] if transposed else j[in_b]
        free_pos = np.full(n, -1, dtype=np.int64)
        free_pos[free] = np.arange(len(free))
        fp = free_pos[col_of]
        sel_f = np.flatnonzero(fp >= 0)
        basis = Basis(
            free=free,
            cols=cols,
            kl=kl,
            ku=ku,
            transposed=transposed,
            sel_b=np.flatnonzero(in_b),
            pos_b=band_col * ldab + (kl + ku + diff),
            sel_f=sel_f,
            # column 0 of the right-hand sides is b; free unknown f is column f + 1
            pos_f=(fp[sel_f] + 1) * m + i[sel_f],
        )
        self._use(A, basis)
        if self.cache is not None:
            # keyed by this A's pattern (a later QP's pattern may differ from the first's)
            self._key = self.cache.key(self.var_node, self.row_node, A)
            self.cache.put(self._key, basis)
        _log.debug(
            "basis QP: %d free unknowns, A_B%s band kl=%d ku=%d", len(free), "ᵀ" if transposed else "", kl, ku
        )

    def _use(self, A: sp.csc_matrix, basis: Basis) -> None:
        self.basis = basis
        self._wide = self._wide or max(basis.kl, basis.ku) > BASIS_BAND_WIDE  # (a cached one too)
        self._ab = np.zeros((basis.ldab, self.m), order="F")
        self._lu = band_lu.BandFactorizer(basis.kl, basis.ku, self.compiled)
        self._sig = (A.indptr.copy(), A.indices.copy())

    def _factor(self, values: np.ndarray):
        """Band LU of ``A_B`` (``A_Bᵀ`` for a transposed basis) from its values, or ``None``."""
        B = self.basis
        ab = self._ab
        assert B is not None and ab is not None and self._lu is not None
        ab.fill(0.0)
        ab.ravel(order="F")[B.pos_b] = values
        lu = self._lu.factor(ab)
        if lu is None:
            _log.debug("basis LU singular")
            return None
        return lu

    def _same_pattern(self, A: sp.csc_matrix) -> bool:
        if self._sig is None:
            return False
        ap, ai = self._sig
        return np.array_equal(ap, A.indptr) and np.array_equal(ai, A.indices)

    def _reduction(self, H, A, b, inertia_correction: bool, inertia_tol: float):
        """``(reduction, A_B⁻¹ b or None)``: the last basis solve's factorization, ``Z`` and
        reduced Hessian when ``A``, ``H`` and the inertia setting are those of that solve
        (a second-order correction: the same matrices, another right-hand side), else new
        ones; ``None`` when the LU fails."""
        B = self.basis
        assert B is not None
        last = self._last_for(A)
        inertia = (inertia_correction, inertia_tol if inertia_correction else 0.0)
        if (
            last is not None
            and last.inertia == inertia
            and last.h_shape == (H.indptr.tobytes(), H.indices.tobytes())
            and np.array_equal(last.h_data, H.data)
        ):
            return last, None
        n = self.n
        data = A.data
        lu = self._factor(data[B.sel_b])
        if lu is None:
            return None
        if lu.ext is not None and not inertia_correction:  # the same arithmetic, compiled
            got = basis_kernels.reduce(lu, B.transposed, B, A, b, H, self.rows, self._h_index)
        else:
            got = basis_kernels.reduce_python(lu.solver(flip=B.transposed)[0], B, A, b, H, self.rows)
        Z, Hr, xb = got.Z, got.Hr, got.xb
        delta = inertia_shift(Hr, Z, inertia_tol) if inertia_correction else 0.0
        Hs = H
        if delta:
            Hr = Hr + delta * (Z.T @ Z)
            Hs = (H + delta * sp.identity(n, format="csc")).tocsc()
        red = _Reduction(
            B,
            inertia,
            data.copy(),
            (H.indptr.tobytes(), H.indices.tobytes()),
            H.data.copy(),
            lu,
            Z,
            Hr,
            Hs,
            delta,
        )
        return red, xb

    def _solve_basis(
        self, H, g, A, b, inertia_correction: bool = False, inertia_tol: float = 0.0
    ) -> QPSolution | None:
        """The null-space solve; ``None`` when the LU fails or the residuals are too large."""
        B = self.basis
        assert B is not None  # picked by the caller before any basis solve
        n, m = self.n, self.m
        got = self._reduction(H, A, b, inertia_correction, inertia_tol)
        if got is None:
            return None
        red, xb0 = got
        Z, Hr, delta = red.Z, red.Hr, red.delta
        H = red.H
        rows, cols = self.rows, B.cols
        if red.lu.ext is not None and not red.inertia[0]:
            st = basis_kernels.step(
                red.lu, B.transposed, Z, Hr, H, A, g, b, rows, cols, xb0, self._h_index, self._a_index
            )
            if st is None or not np.isfinite(st.residual) or st.residual > self.residual_tol * st.scale:
                _log.debug("basis QP (compiled) failed its residual check: redone by the KKT LU")
                return None
            self._last = red
            self.compiled_solves += 1
            return QPSolution(st.d, st.y, np.zeros(0), "solved", 1, 0.0)
        solve_b, solve_bt = red.lu.solver(flip=B.transposed)
        AT = A.T  # CSR view, one per solve

        def particular(bv: np.ndarray, xb: np.ndarray | None = None) -> np.ndarray:
            dp = np.zeros(n)
            dp[cols] = solve_b(bv[rows]) if xb is None else xb
            return dp

        def apply(gv: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
            w = solve_reduced(Hr, -(Z.T @ (gv + H @ dp)), Z)
            if w is None:
                return None
            d = dp + Z @ w
            y = np.empty(m)
            y[rows] = solve_bt(-(H @ d + gv)[cols])
            return d, y

        out = apply(g, particular(b, xb0))
        if out is None:
            return None

        def residuals(d: np.ndarray, y: np.ndarray):
            res_d, res_p = -g - H @ d - AT @ y, b - A @ d
            return (
                res_d,
                res_p,
                max(float(np.max(np.abs(res_d), initial=0.0)), float(np.max(np.abs(res_p), initial=0.0))),
            )

        d, y = out
        scale = max(1.0, float(np.max(np.abs(g), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))
        res_d, res_p, err = residuals(d, y)
        if err > 1e-14 * scale:  # one step of iterative refinement
            corr = apply(-res_d, particular(res_p))
            if corr is not None:
                d, y = d + corr[0], y + corr[1]
                _, _, err = residuals(d, y)
        if not np.isfinite(err) or err > self.residual_tol * scale:
            _log.debug("basis QP residual %.2e (scale %.1e): redone by the KKT LU", err, scale)
            return None
        self._last = red
        return QPSolution(
            d, y, np.zeros(0), "solved", 1, 0.0, regularization=delta, curvature_checked=inertia_correction
        )

    # ------------------------------------------- for the bounds (qp_bounds)
    def _last_for(self, A: sp.csc_matrix) -> _Reduction | None:
        last = self._last
        if (
            last is None
            or self.basis is None
            or last.basis is not self.basis
            or not self._same_pattern(A)
            or not np.array_equal(last.a_data, A.data)
        ):
            return None
        return last

    def null_space(self, A) -> np.ndarray | None:
        """The basis ``Z = [−A_B⁻¹ A_F; I]`` of ``null(A)``, shape (n, r), from the last
        basis solve with this very ``A`` (``None`` when that solve did not take the basis
        path). Exact to rounding, unlike a projected random basis."""
        last = self._last_for(canonical_csc(A))
        return None if last is None else last.Z

    def multipliers(self, A, rhs: np.ndarray) -> np.ndarray | None:
        """``y`` with ``(Aᵀ y)_B = rhs_B`` by the last basis factorization of this ``A``
        (the free rows hold too when ``rhs`` is stationary along ``Z``), or ``None``."""
        last = self._last_for(canonical_csc(A))
        if last is None or self.basis is None:
            return None
        y = np.empty(self.m)
        y[self.rows] = last.lu.solve(np.asarray(rhs)[self.basis.cols], trans=not self.basis.transposed)
        return y
