"""Peer: acados (SQP + HPIPM) on exactly ffplanner's discretization of the serial task.

The field's reference for this kind of problem. One shooting stage per grid node
(N − 1 intervals); the generalized-α update (Bastos, Seifried & Brüls 2013, Eqs. 9–20)
is linear, so it is acados' DISCRETE dynamics; the equations of motion and the servo
constraints are nonlinear path equalities ``lh = h(x) = uh`` at every node:

- state ``x_k = (q_k, v_k, z_k, qdd_k, u_k)`` with ``z = a − qdd``, so that the
  consistent start ``a_1 = qdd_1`` is the bound ``z_1 = 0``;
- control ``w_k = (qdd_{k+1}, u_{k+1})``; ``x_{k+1} = F(x_k, w_k)`` with
  ``(1 − α_m) a_{k+1} = (1 − α_f) qdd_{k+1} + α_f qdd_k − α_m a_k`` and the Newmark
  formulae for ``v`` and ``q``;
- ``h(x_k) = [M qdd + h + K q + D v − A u; y(q_k)] = [0; y_d(t_k)]`` (terminal stage too);
- cost LINEAR_LS, which acados scales by the step ``h`` on the stages:
  ``h β_k² + ε h ‖u_k‖²`` for ``k < N`` and ``ε h ‖u_N‖²`` at the end, i.e. ffplanner's
  objective with its regularization (J is reported without the ε term).

Solver: SQP with full steps, Gauss–Newton Hessian (the cost's, as ffplanner's
default), HPIPM with partial condensing in its default mode (BALANCE) or ROBUST; the
SPEED modes end in QP status 3 (QP iterations exhausted) on these equalities. The
guess is ffplanner's own cold rigid guess (:func:`ffplanner.transcription.guess.rigid_guess`),
computed once, set anew with zero multipliers before every solve.

Installing (offline, from PyPI): the ``comma-deps-acados`` wheel ships acados, HPIPM,
BLASFEO, qpOASES and the template renderer, and overwrites ``casadi`` with a slim build
for another Python; put CasADi back over it (see :data:`INSTALL`). Code generation
needs a C compiler.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import (
    EPS_U,
    SERIAL,
    SERIAL_TASK,
    Sample,
    casadi_serial_model,
    generalized_alpha,
    serial_grid,
    serial_objective,
    serial_reference,
)
from benchmarks.peers import Peer

INSTALL = (
    "pip install -e '.[acados]' && pip install -c constraints.txt --force-reinstall --no-deps casadi "
    "(comma-deps-acados overwrites casadi with a slim build for another Python)"
)
_LIBS = ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so")
HPIPM_MODES = ("BALANCE", "ROBUST")


def _acados_env() -> Any:
    """Point acados' template at the wheel's installation and preload its libraries
    (``LD_LIBRARY_PATH`` is read at process start only, so ``RTLD_GLOBAL`` instead)."""
    import acados

    os.environ.setdefault("ACADOS_SOURCE_DIR", acados.DIR)
    os.environ.setdefault("TERA_PATH", acados.TERA_PATH)
    os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", acados.TEMPLATE_DIR)
    for lib in _LIBS:
        ctypes.CDLL(os.path.join(acados.LIB_DIR, lib), mode=ctypes.RTLD_GLOBAL)
    return acados


class AcadosSQP(Peer):
    """acados SQP + HPIPM (partial condensing, Gauss–Newton), code generated per N."""

    name = "acados"
    label = "acados SQP + HPIPM (generated C)"

    def __init__(
        self,
        nodes: int,
        task_path: Path = SERIAL_TASK,
        hpipm_mode: str = "BALANCE",
        cond_N: int | None = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(nodes)
        if hpipm_mode not in HPIPM_MODES:
            raise ValueError(f"hpipm_mode must be one of {HPIPM_MODES}, got {hpipm_mode!r}")
        self.task_path, self.hpipm_mode, self.cond_N, self.verbose = task_path, hpipm_mode, cond_N, verbose
        self.workdir: Path | None = None

    @classmethod
    def missing(cls) -> str | None:
        try:
            acados = _acados_env()
        except (ImportError, OSError) as exc:
            return f"acados is not installed ({exc}): {INSTALL}"
        try:
            import casadi

            casadi.SX.sym("x")
            from acados.acados_template import AcadosOcpSolver  # noqa: F401
        except (ImportError, AttributeError) as exc:
            return f"acados found at {acados.DIR} but CasADi does not load ({exc}): {INSTALL}"
        if shutil.which(os.environ.get("CC", "gcc")) is None and shutil.which("cc") is None:
            return "acados generates C code and needs a C compiler (apt-get install gcc make)"
        if shutil.which("make") is None:
            return "acados builds its generated code with make (apt-get install make)"
        return None

    # ------------------------------------------------------------------ build
    def _guess(self) -> np.ndarray:
        """ffplanner's rigid guess as acados states, (N, 19)."""
        from ffplanner.problem.task import load_task
        from ffplanner.transcription.guess import rigid_guess
        from ffplanner.transcription.nlp import transcribe

        task = load_task(self.task_path).override(nodes=self.nodes, tol=0)
        nlp = transcribe(task.problem, task.transcription)
        z = nlp.split(rigid_guess(nlp, task.problem.seed))
        if z["q"].shape[1] != 4 or z["u"].shape[1] != 3:
            raise ValueError(f"{self.task_path} is not the serial cart (nq = 4, nu = 3)")
        return np.hstack([z["q"], z["v"], z["a"] - z["qdd"], z["qdd"], z["u"]])

    def build(self) -> dict[str, float]:
        _acados_env()
        import casadi as ca
        from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

        t0 = time.perf_counter()
        N = self.nodes
        t, h = serial_grid(N)
        self.h, self.yd = h, serial_reference(t)
        self.x0 = self._guess()
        t_guess = time.perf_counter() - t0
        am, af, gam, bet = generalized_alpha(SERIAL["rho_inf"])
        dyn, out = casadi_serial_model(ca)
        self.out = out
        x = ca.SX.sym("x", 19)
        w = ca.SX.sym("w", 7)
        q, v, z, qdd, u = x[0:4], x[4:8], x[8:12], x[12:16], x[16:19]
        a = z + qdd
        qdd1, u1 = w[0:4], w[4:7]
        a1 = ((1 - af) * qdd1 + af * qdd - am * a) / (1 - am)
        v1 = v + (1 - gam) * h * a + gam * h * a1
        q1 = q + h * v + (0.5 - bet) * h**2 * a + bet * h**2 * a1
        hx = ca.vertcat(dyn(q, v, qdd, u), out(q))

        model = AcadosModel()
        model.name = f"ffp_serial_{N}"
        model.x, model.u = x, w
        model.disc_dyn_expr = ca.vertcat(q1, v1, a1 - qdd1, qdd1, u1)
        model.con_h_expr = hx
        model.con_h_expr_e = hx

        ocp = AcadosOcp()
        ocp.model = model
        self.workdir = Path(tempfile.mkdtemp(prefix="ffp-acados-"))
        ocp.code_export_directory = str(self.workdir / "c_generated_code")
        ocp.dims.N = N - 1
        so = ocp.solver_options
        so.tf = (N - 1) * h
        so.integrator_type = "DISCRETE"
        ocp.cost.cost_type = ocp.cost.cost_type_e = "LINEAR_LS"
        Vx = np.zeros((4, 19))
        Vx[0, 3] = 1.0  # β
        Vx[1:, 16:19] = np.eye(3)  # u
        ocp.cost.Vx, ocp.cost.Vu = Vx, np.zeros((4, 7))
        ocp.cost.W = np.diag([2.0, 2 * EPS_U, 2 * EPS_U, 2 * EPS_U])
        ocp.cost.yref = np.zeros(4)
        ocp.cost.Vx_e = Vx[1:]
        ocp.cost.W_e = 2 * EPS_U * h * np.eye(3)  # the terminal cost is not scaled by h
        ocp.cost.yref_e = np.zeros(3)
        bound = np.r_[np.zeros(4), self.yd[0]]
        c = ocp.constraints
        c.constr_type = "BGH"
        c.lh = c.uh = c.lh_e = c.uh_e = bound
        c.idxbx_0 = np.arange(8, 12)  # z_1 = 0: the consistent start
        c.lbx_0 = c.ubx_0 = np.zeros(4)
        c.idxbxe_0 = np.arange(4)
        so.nlp_solver_type = "SQP"
        so.hessian_approx = "GAUSS_NEWTON"
        so.qp_solver = "PARTIAL_CONDENSING_HPIPM"
        so.hpipm_mode = self.hpipm_mode
        if self.cond_N is not None:
            so.qp_solver_cond_N = self.cond_N
        # ffplanner's tolerances (task file: tol_constraint, tol_stationarity)
        so.nlp_solver_max_iter = 100
        so.nlp_solver_tol_eq = 1e-10
        so.nlp_solver_tol_stat = 1e-7
        so.nlp_solver_tol_ineq = 1e-10
        so.nlp_solver_tol_comp = 1e-10
        so.qp_solver_iter_max = 200
        so.print_level = 1 if self.verbose else 0
        t_model = time.perf_counter() - t0 - t_guess
        t1 = time.perf_counter()
        self.solver = AcadosOcpSolver(ocp, json_file=str(self.workdir / "ocp.json"), verbose=self.verbose)
        t_codegen = time.perf_counter() - t1
        t2 = time.perf_counter()
        for k in range(N):  # the servo targets y_d(t_k): part of the problem, set once
            target = np.r_[np.zeros(4), self.yd[k]]
            self.solver.constraints_set(k, "lh", target)
            self.solver.constraints_set(k, "uh", target)
        t_targets = time.perf_counter() - t2
        return {
            "build_s": time.perf_counter() - t0,
            "guess_s": t_guess,
            "model_s": t_model + t_targets,
            "codegen_s": t_codegen,
        }

    # ------------------------------------------------------------------ solve
    def _cold_start(self) -> None:
        s, N, x0 = self.solver, self.nodes, self.x0
        for k in range(N):
            s.set(k, "x", x0[k])
            s.set(k, "lam", np.zeros(np.asarray(s.get(k, "lam")).size))
            if k < N - 1:
                s.set(k, "u", np.r_[x0[k + 1, 12:16], x0[k + 1, 16:19]])
                s.set(k, "pi", np.zeros(19))

    def solve(self) -> Sample:
        t0 = time.perf_counter()
        self._cold_start()
        t1 = time.perf_counter()
        status = self.solver.solve()
        t2 = time.perf_counter()
        stat = {k: float(np.asarray(self.solver.get_stats(k)).ravel()[0]) for k in ("time_tot", "time_qp")}
        X = np.array([self.solver.get(k, "x") for k in range(self.nodes)])
        servo = np.array([np.asarray(self.out(X[k, :4])).ravel() for k in range(self.nodes)]) - self.yd
        return Sample(
            serial_objective(X[:, 3], self.h),
            int(np.asarray(self.solver.get_stats("sqp_iter")).ravel()[0]),
            status == 0,
            t1 - t0,
            t2 - t1,
            {
                "status": int(status),
                "acados_time_tot_s": stat["time_tot"],
                "acados_time_qp_s": stat["time_qp"],
                "qp_iterations": int(np.sum(np.asarray(self.solver.get_stats("qp_iter")))),
                "max_servo_error": float(np.max(np.abs(servo))),
                "max_abs_u": np.abs(X[:, 16:19]).max(axis=0).tolist(),
                "hpipm_mode": self.hpipm_mode,
            },
        )

    def close(self) -> None:
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)
            self.workdir = None
