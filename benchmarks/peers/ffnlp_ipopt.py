"""Peer: ffplanner's own NLP (same constraints, Jacobian and Hessian approximation)
handed to IPOPT through CasADi callbacks: the same problem, another solver.

The transcription, the callbacks and ``nlpsol`` are the one-time build; the rigid
guess is computed anew for every solve, as ffplanner does.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import SERIAL_TASK, Sample
from benchmarks.peers import Peer
from benchmarks.peers.casadi_ipopt import casadi_missing, ipopt_options


def callbacks(ca: Any, nlp: Any) -> dict[str, Any]:
    """CasADi callbacks over an :class:`~ffplanner.transcription.nlp.NLP` (Euclidean case):
    ``f``, ``g``, ``grad_f``, ``jac_g`` (the fixed CSC pattern) and ``hess_lag``
    (ffplanner's Lagrangian Hessian, upper triangle)."""
    import scipy.sparse as sp

    n, m = nlp.n, nlp.n_eq
    x0 = np.zeros(nlp.n_store)
    _, J0 = nlp.constraints_and_jacobian(x0)
    J0 = J0.tocsc()
    J0.sort_indices()
    H0 = sp.triu(nlp.lagrangian_hessian(x0, np.zeros(m))).tocsc()
    H0.sort_indices()
    spJ = ca.Sparsity(m, n, J0.indptr.tolist(), J0.indices.tolist())
    spH = ca.Sparsity(n, n, H0.indptr.tolist(), H0.indices.tolist())
    dense = ca.Sparsity.dense

    def csc_values(M: Any, ref: Any) -> np.ndarray:
        M = M.tocsc()
        M.sort_indices()
        if not (np.array_equal(M.indptr, ref.indptr) and np.array_equal(M.indices, ref.indices)):
            raise RuntimeError("sparsity pattern changed between evaluations")
        return M.data

    class _CB(ca.Callback):
        def __init__(self, name, n_in, out_sp, fn, jac=None):
            ca.Callback.__init__(self)
            self._n_in, self._out_sp, self._fn, self._jac = n_in, out_sp, fn, jac
            self._jac_cb = None
            self.construct(name, {"enable_fd": False})

        def has_jacobian(self):
            return self._jac is not None

        def get_jacobian(self, name, inames, onames, opts):
            # inputs (x, p, nominal output), outputs (d out/dx, d out/dp)
            m_out = self._out_sp[0].size1()
            self._jac_cb = _CB(
                name, [(n, 1), (0, 1), (m_out, 1)], [self._jac[0], ca.Sparsity(m_out, 0)], self._jac[1]
            )
            return self._jac_cb

        def get_n_in(self):
            return len(self._n_in)

        def get_n_out(self):
            return len(self._out_sp)

        def get_sparsity_in(self, i):
            return dense(*self._n_in[i])

        def get_sparsity_out(self, i):
            return self._out_sp[i]

        def eval(self, args):
            return self._fn(*[np.asarray(a).ravel() for a in args])

    def f(x, p):
        return [nlp.objective(x)]

    def g(x, p):
        return [nlp.constraints(x)]

    def grad_f(x, p):
        return [nlp.objective(x), nlp.objective_gradient(x)]

    def jac_g(x, p):
        c, Jc = nlp.constraints_and_jacobian(x)
        return [c, ca.DM(spJ, csc_values(Jc, J0))]

    def hess_lag(x, p, lam_f, lam_g):
        # ffplanner's H is ∇²(f + yᵀc) (constraint curvature only when exact); IPOPT wants
        # ∇²(σ f + λᵀc) = σ ∇²(f + (λ/σ)ᵀc); σ = 0 (restoration) is taken as a tiny σ
        sigma = max(float(lam_f[0]), 1e-12)
        H = nlp.lagrangian_hessian(x, lam_g / sigma) * sigma
        return [ca.DM(spH, csc_values(sp.triu(H), H0))]

    def jac_f(x, p, out):
        return [nlp.objective_gradient(x)[None, :], np.zeros((1, 0))]

    def jac_g_only(x, p, out):
        return [jac_g(x, p)[1], np.zeros((m, 0))]

    ins2 = [(n, 1), (0, 1)]
    return {
        "f": _CB("f", ins2, [dense(1, 1)], f, (dense(1, n), jac_f)),
        "g": _CB("g", ins2, [dense(m, 1)], g, (spJ, jac_g_only)),
        "grad_f": _CB("grad_f", ins2, [dense(1, 1), dense(n, 1)], grad_f),
        "jac_g": _CB("jac_g", ins2, [dense(m, 1), spJ], jac_g),
        "hess_lag": _CB("hess_lag", ins2 + [(1, 1), (m, 1)], [spH], hess_lag),
    }


class FFNlpIpopt(Peer):
    """ffplanner's transcription and guess, solved by IPOPT via callbacks."""

    name = "ipopt_ffnlp"
    label = "ffplanner's NLP + IPOPT"

    def __init__(
        self, nodes: int, task_path: Path = SERIAL_TASK, tol: float = 1e-8, constr_viol_tol: float = 1e-10
    ) -> None:
        super().__init__(nodes)
        self.task_path, self.tol, self.constr_viol_tol = task_path, tol, constr_viol_tol

    @classmethod
    def missing(cls) -> str | None:
        return casadi_missing()

    def build(self) -> dict[str, float]:
        import casadi as ca

        from ffplanner.problem.task import load_task
        from ffplanner.transcription.nlp import transcribe

        t0 = time.perf_counter()
        self.task = load_task(self.task_path).override(nodes=self.nodes, tol=0)
        self.nlp = nlp = transcribe(self.task.problem, self.task.transcription)
        if not nlp.euclidean or nlp.n_in:
            raise NotImplementedError("the IPOPT callback peer covers Euclidean, equality-only NLPs")
        self.cbs = cbs = callbacks(ca, nlp)
        xs = ca.MX.sym("x", nlp.n)
        prob = {"x": xs, "f": cbs["f"](xs, ca.MX(0, 1)), "g": cbs["g"](xs, ca.MX(0, 1))}
        opts = {
            **ipopt_options(self.tol, self.constr_viol_tol),
            "grad_f": cbs["grad_f"],
            "jac_g": cbs["jac_g"],
            "hess_lag": cbs["hess_lag"],
        }
        self.solver = ca.nlpsol("ffnlp", "ipopt", prob, opts)
        return {"build_s": time.perf_counter() - t0}

    def solve(self) -> Sample:
        from ffplanner.transcription.guess import rigid_guess

        t0 = time.perf_counter()
        x0 = rigid_guess(self.nlp, self.task.problem.seed)
        t1 = time.perf_counter()
        sol = self.solver(x0=x0, lbg=0, ubg=0)
        t2 = time.perf_counter()
        st = self.solver.stats()
        x = np.asarray(sol["x"]).ravel()
        return Sample(
            self.nlp.objective(x, regularized=False),
            int(st["iter_count"]),
            bool(st["success"]),
            t1 - t0,
            t2 - t1,
            {
                "status": st["return_status"],
                "max_constraint_violation": float(np.max(np.abs(self.nlp.constraints(x)))),
                "hessian": self.nlp.options.hessian,
            },
        )
