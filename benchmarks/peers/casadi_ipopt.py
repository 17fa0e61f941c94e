"""Peer: the serial task written by hand in CasADi SX, exact Hessian, IPOPT + MUMPS.

What a user would write instead of ffplanner: the hand-derived Lagrangian dynamics of
:mod:`benchmarks.common`, the generalized-α equalities (Bastos, Seifried & Brüls 2013,
Eqs. 9–20) with the consistent start ``a_1 = qdd_1`` and ``ε Σ h ‖u‖²``, the analytic
inverse-kinematics guess on the same elbow branch. ``nlpsol`` (which generates the
Jacobian and the Hessian) is the one-time build.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from benchmarks.common import (
    EPS_U,
    SERIAL,
    Sample,
    casadi_serial_model,
    generalized_alpha,
    serial_grid,
    serial_ik_guess,
    serial_reference,
)
from benchmarks.peers import Peer

INSTALL = "pip install -e '.[bench]' (CasADi with IPOPT)"


def casadi_missing() -> str | None:
    """Why CasADi's IPOPT cannot be used here, or ``None``."""
    try:
        import casadi
    except ImportError as exc:
        return f"CasADi is not installed or does not load ({exc}): {INSTALL}"
    if not casadi.has_nlpsol("ipopt"):
        return f"CasADi {casadi.__version__} has no IPOPT plugin: {INSTALL}"
    return None


def ipopt_options(tol: float, constr_viol_tol: float) -> dict[str, Any]:
    return {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": constr_viol_tol,
        "ipopt.linear_solver": "mumps",
        "ipopt.max_iter": 500,
    }


class CasadiIpopt(Peer):
    """CasADi SX by hand + IPOPT (exact Hessian, MUMPS)."""

    name = "casadi_sx"
    label = "CasADi SX by hand + IPOPT"

    def __init__(self, nodes: int, tol: float = 1e-8, constr_viol_tol: float = 1e-10) -> None:
        super().__init__(nodes)
        self.tol, self.constr_viol_tol = tol, constr_viol_tol

    @classmethod
    def missing(cls) -> str | None:
        return casadi_missing()

    def build(self) -> dict[str, float]:
        import casadi as ca

        t0 = time.perf_counter()
        N = self.nodes
        t, h = serial_grid(N)
        yd = serial_reference(t)
        am, af, gam, bet = generalized_alpha(SERIAL["rho_inf"])
        dyn, out = casadi_serial_model(ca)
        X = ca.SX.sym("x", 19, N)  # per node: q(4) v(4) qdd(4) a(4) u(3)
        q, v, qdd, a, u = X[0:4, :], X[4:8, :], X[8:12, :], X[12:16, :], X[16:19, :]
        g = [a[:, 0] - qdd[:, 0]]
        J = ca.SX(0)
        Jreg = ca.SX(0)
        for k in range(N):
            g.append(dyn(q[:, k], v[:, k], qdd[:, k], u[:, k]))
            g.append(out(q[:, k]) - yd[k])
            if k < N - 1:
                J += h * q[3, k] ** 2
            Jreg += EPS_U * h * ca.sumsqr(u[:, k])
        for k in range(N - 1):
            g.append(v[:, k + 1] - v[:, k] - (1 - gam) * h * a[:, k] - gam * h * a[:, k + 1])
            g.append(
                q[:, k + 1] - q[:, k] - h * v[:, k] - (0.5 - bet) * h**2 * a[:, k] - bet * h**2 * a[:, k + 1]
            )
            g.append((1 - am) * a[:, k + 1] + am * a[:, k] - (1 - af) * qdd[:, k + 1] - af * qdd[:, k])
        x = ca.vec(X)
        t_model = time.perf_counter() - t0
        nlp = {"x": x, "f": J + Jreg, "g": ca.vertcat(*g)}
        self.solver = ca.nlpsol("serial", "ipopt", nlp, ipopt_options(self.tol, self.constr_viol_tol))
        self.J = ca.Function("J", [x], [J])
        self.dyn, self.t, self.yd, self.h = dyn, t, yd, h
        total = time.perf_counter() - t0
        return {"build_s": total, "model_s": t_model, "nlpsol_s": total - t_model}

    def solve(self) -> Sample:
        t0 = time.perf_counter()
        x0 = serial_ik_guess(self.t, self.yd, self.h, self.dyn).ravel()
        t1 = time.perf_counter()
        sol = self.solver(x0=x0, lbg=0, ubg=0)
        t2 = time.perf_counter()
        st = self.solver.stats()
        xs = np.asarray(sol["x"]).ravel()
        Z = xs.reshape(self.nodes, 19)
        return Sample(
            float(self.J(xs)),
            int(st["iter_count"]),
            bool(st["success"]),
            t1 - t0,
            t2 - t1,
            {
                "status": st["return_status"],
                "max_constraint_violation": float(np.max(np.abs(np.asarray(sol["g"]).ravel()))),
                "max_abs_u": np.abs(Z[:, 16:19]).max(axis=0).tolist(),
            },
        )
