"""A QP backend for inequality rows: equality solve + null-space reduction.

``min ½ dᵀ H d + gᵀ d  s.t.  A d = b,  lo ≤ C d ≤ up`` (ProxSuite's sign convention for
the multipliers: ``H d + g + Aᵀ y + Cᵀ z = 0``).

ProxSuite's sparse backend fails on these QPs (docs/solver.md, "Why not ProxSuite").
Here instead:

1. the equality-constrained QP is solved exactly by :class:`ffplanner.solvers.qp_basis.BasisQP`
   (a basis of the constraint Jacobian, or the banded KKT LU); if ``C d`` is within the
   bounds, that is the answer;
2. otherwise ``Z`` is that solve's own null-space basis ``[−A_B⁻¹ A_F; I]``,
   orthonormalized (when the basis path was not taken: ``r + 4`` random vectors
   projected by one LU of ``[[I, Aᵀ], [A, 0]]``);
3. the reduced QP in ``w`` (``d = d₀ + Z w``, ``r`` unknowns) is whitened by the
   eigen-decomposition of ``Zᵀ H Z`` into a least-distance problem, solved exactly by
   Lawson & Hanson's NNLS reduction, then polished on its active set by one
   small equality-constrained solve (NNLS alone leaves bounds that pin the step ~1e-9
   off);
4. if no ``w`` satisfies the bounds (an LP in ``r + 1`` unknowns, HiGHS), the bounds
   are ignored while the equalities are far from holding (``‖b‖∞ > 1e-6``: the plain
   equality step); then they are relaxed by about the smallest possible amount ``t``
   (elastic mode) and the step moves towards feasibility; when the equalities hold
   (``‖b‖∞ ≤ 1e-8``) and ``t > 0`` the status is ``"infeasible"`` (locally: the
   linearization at an equality-feasible iterate cannot meet the bounds).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from scipy.optimize import linprog

from ffplanner.solvers.qp import QPSolution
from ffplanner.solvers.qp_basis import BasisQP

_log = logging.getLogger(__name__)

_INF = 1e19  # bounds beyond this are "none"


class BoundsQP:
    """Equality KKT solve with a dense reduced QP for the active bounds.

    Args:
        var_node, row_node: node of each variable / equality row (banded ordering).
        n_in: number of inequality rows.
        feas_tol: accepted bound violation of the step [units of the rows].
        seed: seed of the random vectors that span the null space.
        scope: the model's digest, for the basis cache's refusals.
    """

    def __init__(
        self,
        var_node: np.ndarray,
        row_node: np.ndarray,
        n_in: int,
        feas_tol: float = 1e-11,
        seed: int = 0,
        scope: bytes = b"",
    ) -> None:
        self.eq = BasisQP(var_node, row_node, scope=scope)  # equality solves (basis, or KKT LU)
        self.n, self.m, self.n_in = len(var_node), len(row_node), n_in
        self.feas_tol = feas_tol
        self.rng = np.random.default_rng(seed)
        self.last_relaxation = 0.0

    def _projector(self, A: sp.spmatrix):
        n = self.n
        K = sp.bmat([[sp.identity(n, format="csc"), A.T], [A, None]], format="csc")
        p = self.eq.kkt.perm
        lu = spl.splu(
            K[p][:, p].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.1, options={"SymmetricMode": False}
        )

        def solve(rhs: np.ndarray) -> np.ndarray:
            out = np.empty_like(rhs)
            out[p] = lu.solve(rhs[p])
            for _ in range(2):  # iterative refinement: the KKT matrix is ill-conditioned
                res = rhs - K @ out
                corr = np.empty_like(rhs)
                corr[p] = lu.solve(res[p])
                out += corr
            return out

        return solve

    def _projected_basis(self, proj, r: int) -> np.ndarray:
        """An orthonormal basis of ``null(A)`` from ``r + 4`` projected random vectors."""
        n, m = self.n, self.m
        R = self.rng.standard_normal((n, r + 4))
        P = proj(np.vstack([R, np.zeros((m, r + 4))]))[:n]
        U, S, _ = np.linalg.svd(P, full_matrices=False)
        if len(S) > r and S[r] > 1e-3 * S[r - 1]:
            _log.warning(
                "null space of the equality Jacobian not clean: singular values %.2e / %.2e", S[r - 1], S[r]
            )
        Z = U[:, :r]
        for _ in range(2):  # refine: project the basis onto null(A) again, re-orthonormalize
            Z = np.linalg.qr(proj(np.vstack([Z, np.zeros((m, r))]))[:n])[0]
        return Z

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
        """The QP with bounds; ``inertia_correction`` and ``inertia_tol`` as in
        :meth:`BasisQP.solve` (the reduced bound QP then uses the same ``H + δ I``)."""
        t0 = time.perf_counter()
        s0 = self.eq.solve(H, g, A, b, inertia_correction=inertia_correction, inertia_tol=inertia_tol)
        if s0.status != "solved" or self.n_in == 0 or C is None:
            return s0
        if s0.regularization:
            H = (H + s0.regularization * sp.identity(self.n, format="csc")).tocsc()
        d0 = s0.d
        Cd = C @ d0
        if np.all(Cd >= lo - self.feas_tol) and np.all(Cd <= up + self.feas_tol):
            s0.z = np.zeros(self.n_in)
            s0.time_s = time.perf_counter() - t0
            return s0
        n, m = self.n, self.m
        r = n - m
        lo_r, up_r = lo - Cd, up - Cd
        if r <= 0:  # the equalities fix the step: nothing left to satisfy the bounds
            return QPSolution(d0, s0.y, np.zeros(self.n_in), "infeasible", 1, time.perf_counter() - t0)
        Zb = self.eq.null_space(A)
        proj = None
        if Zb is not None:
            # the basis solve's own Z = [−A_B⁻¹ A_F; I]: exact to rounding (A Z ≈ 1e-16),
            # where a projected random basis keeps ~1e-10 and stalls the SQP at ‖c‖ ≈ 1e-9
            # with the stabilized servo constraints (measured on robots/serial_cart/limits.yaml)
            Z = np.linalg.qr(Zb)[0]
        else:
            try:
                proj = self._projector(A)
            except RuntimeError:
                return QPSolution(d0, s0.y, np.zeros(self.n_in), "failed", 0, time.perf_counter() - t0)
            Z = self._projected_basis(proj, r)
        HZ = H @ Z
        Hr = Z.T @ HZ
        Hr = 0.5 * (Hr + Hr.T)
        gr = Z.T @ (H @ d0 + g)
        G = np.asarray(C @ Z)
        lam, V = np.linalg.eigh(Hr)
        lam = np.maximum(lam, 1e-14 * max(1.0, float(lam.max(initial=0.0))))
        T = V / np.sqrt(lam)  # w = T ŵ  →  ½ ŵᵀ ŵ
        # phase 1: the smallest uniform relaxation t that makes the bounds reachable
        has_lo, has_up = lo_r > -_INF, up_r < _INF
        v0 = float(max(np.max(lo[has_lo], initial=0.0), np.max(-up[has_up], initial=0.0), 0.0))
        A_ub = np.vstack(
            [np.c_[G[has_up], -np.ones(has_up.sum())], np.c_[-G[has_lo], -np.ones(has_lo.sum())]]
        )
        b_ub = np.concatenate([up_r[has_up], -lo_r[has_lo]])
        lp = linprog(
            np.r_[np.zeros(r), 1.0],
            A_ub=A_ub,
            b_ub=b_ub,
            bounds=[(None, None)] * r + [(0.0, None)],
            method="highs",
        )
        if lp.status != 0:
            _log.warning("phase-1 LP failed: %s", lp.message)
            return QPSolution(d0, s0.y, np.zeros(self.n_in), "failed", 0, time.perf_counter() - t0)
        t_min = float(lp.x[-1])
        status = "solved"
        relax = 0.0
        if t_min > self.feas_tol:
            if float(np.max(np.abs(b), initial=0.0)) > 1e-6:
                # unreachable bounds far from equality feasibility: an elastic step here
                # is huge and blocks the line search (measured); take the equality step
                # and decide once the equalities hold
                _log.info(
                    "QP bounds unreachable by %.3e while ||c|| = %.1e: equality step",
                    t_min,
                    float(np.max(np.abs(b))),
                )
                s0.z = np.zeros(self.n_in)
                s0.time_s = time.perf_counter() - t0
                return s0
            # 1 % more than the least relaxation: NNLS fails on a point-like set (measured)
            relax = t_min * (1 + 1e-2) + self.feas_tol
            if float(np.max(np.abs(b), initial=0.0)) <= 1e-8:
                # the equalities hold and their linearization cannot meet the bounds:
                # locally infeasible (an elastic step would be rejected by the SQP's
                # merit function, which does not weigh bound violations: measured)
                status = "infeasible"
                _log.warning(
                    "bounds unreachable: the least violation of the linearized "
                    "problem is %.3e (now %.3e) at an iterate satisfying the "
                    "equalities",
                    t_min,
                    v0,
                )
            _log.info("QP bounds unreachable by %.3e (current violation %.3e): elastic step", t_min, v0)
        self.last_relaxation = relax
        lo_w = np.where(has_lo, lo_r - relax, -_INF)
        up_w = np.where(has_up, up_r + relax, _INF)
        Gw = G @ T
        w_hat, z, ok = _least_distance(Gw, -(T.T @ gr), lo_w, up_w, has_lo, has_up)
        if not ok:
            return QPSolution(d0, s0.y, np.zeros(self.n_in), "failed", 1, time.perf_counter() - t0)
        w = T @ w_hat
        w, z = _polish(Hr, gr, G, lo_w, up_w, w, z, self.feas_tol)
        d = d0 + Z @ w
        # equality multipliers: Aᵀ y = −(H d + g + Cᵀ z) (exact on the basis rows; least
        # squares through the projector otherwise)
        rr = H @ d + g + C.T @ z
        y = self.eq.multipliers(A, -rr) if proj is None else None
        if y is None:
            proj = proj or self._projector(A)
            y = proj(np.concatenate([-rr, np.zeros(m)]))[n:]
        Cw = G @ w
        viol = float(max(np.max(lo_w - Cw, initial=0.0), np.max(Cw - up_w, initial=0.0)))
        if viol > 1e-8 * max(1.0, float(np.max(np.abs(lo_r[has_lo]), initial=0.0))):
            _log.warning("reduced QP: bound violation %.2e after the least-distance solve", viol)
            status = "failed" if status == "solved" else status
        return QPSolution(
            d,
            y,
            z,
            status,
            2,
            time.perf_counter() - t0,
            regularization=s0.regularization,
            curvature_checked=s0.curvature_checked,
        )


def _polish(
    Hr: np.ndarray,
    gr: np.ndarray,
    G: np.ndarray,
    lo: np.ndarray,
    up: np.ndarray,
    w: np.ndarray,
    z: np.ndarray,
    tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-solve the reduced QP on the active set the least-distance solve found, as an
    equality-constrained problem (``[[Hr, G_Aᵀ], [G_A, 0]]``, at most r + |A| unknowns).

    NNLS leaves the active bounds violated by ~1e-9 when they pin the step (as many
    active bounds as free directions: seen with the stabilized servo constraints, where
    the SQP then stalled at a bound violation of 1e-9). The polished solution is taken
    only if it keeps every bound, and the multipliers' signs, within ``tol``."""
    act = np.flatnonzero(z != 0.0)
    if act.size == 0:
        return w, z
    r = len(w)
    target = np.where(z[act] < 0.0, lo[act], up[act])
    K = np.block([[Hr, G[act].T], [G[act], np.zeros((act.size, act.size))]])
    try:
        sol = np.linalg.solve(K, np.concatenate([-gr, target]))
    except np.linalg.LinAlgError:
        return w, z
    w_p, z_a = sol[:r], sol[r:]
    Gw = G @ w_p
    scale = max(1.0, float(np.max(np.abs(target))))
    keeps = (
        np.all(Gw >= lo - tol * scale)
        and np.all(Gw <= up + tol * scale)
        and np.all(z_a * np.sign(z[act]) >= -1e-9 * max(1.0, float(np.max(np.abs(z[act])))))
    )
    if not (np.all(np.isfinite(sol)) and keeps):
        return w, z
    z_p = np.zeros_like(z)
    z_p[act] = z_a
    return w_p, z_p


def _least_distance(
    E: np.ndarray, c: np.ndarray, lo: np.ndarray, up: np.ndarray, has_lo: np.ndarray, has_up: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """``min ½‖ŵ − c‖²  s.t.  lo ≤ E ŵ ≤ up`` exactly, by Lawson & Hanson's reduction of
    least-distance programming to NNLS (finite active-set method; no tolerances to tune).

    Returns ``(ŵ, z, ok)`` with ``z`` the multipliers of the rows of ``E`` in ProxSuite's
    convention (``ŵ − c + Eᵀ z = 0``, ``z < 0`` at active lower bounds, ``> 0`` at upper).
    """
    from scipy.optimize import nnls

    n_in, r = E.shape
    # x = ŵ − c:  min ½‖x‖²  s.t.  F x ≥ f
    rows_lo = np.flatnonzero(has_lo)
    rows_up = np.flatnonzero(has_up)
    F = np.vstack([E[rows_lo], -E[rows_up]])
    f = np.concatenate([lo[rows_lo] - E[rows_lo] @ c, -(up[rows_up] - E[rows_up] @ c)])
    z = np.zeros(n_in)
    if F.shape[0] == 0:
        return c.copy(), z, True
    scale = 1.0 / np.maximum(np.linalg.norm(F, axis=1), 1e-300)
    Fs, fs = F * scale[:, None], f * scale
    if np.all(fs <= 0.0):  # x = 0 is feasible
        return c.copy(), z, True
    M = np.vstack([Fs.T, fs[None, :]])  # (r + 1, p)
    rhs = np.zeros(r + 1)
    rhs[-1] = 1.0
    u, _ = nnls(M, rhs, maxiter=50 * M.shape[1])
    rho = M @ u - rhs
    _log.debug("LDP: rho_end %.3e, |u| %.3e", rho[-1], np.abs(u).max())
    if abs(rho[-1]) < 1e-14:
        return c.copy(), z, False  # the constraints are inconsistent
    x = -rho[:r] / rho[-1]
    lam = u / (-rho[-1]) * scale  # multipliers of F x >= f
    nl = len(rows_lo)
    z[rows_lo] -= lam[:nl]
    z[rows_up] += lam[nl:]
    return x + c, z, True
