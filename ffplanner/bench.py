"""Benchmarks: ffplanner against what a user would write instead, and scaling studies.

Everything here is measured by scripts (``scripts/bench_serial.py``, ``scripts/bench/``,
``ffplanner bench``), never by timed unit tests. Three solvers of the serial reference
task (the paper's §3.1) run side by side in one process:

- ``ffplanner``: :func:`ffplanner.planner.plan` (transcription + rigid guess + SQP).
- ``casadi_sx`` (peer a): the same task written by hand in CasADi SX — planar
  Lagrangian dynamics of the cart and three arms, the generalized-α equalities with
  the consistent start ``a_1 = qdd_1`` and ``ε Σ h ‖u‖²`` (``ε = 1e-8``), exact Hessian
  from CasADi, IPOPT with MUMPS. Its initial guess is the analytic two-link inverse
  kinematics of the rigid machine on the same elbow branch.
- ``ipopt_ffnlp`` (peer b): ffplanner's own NLP (same constraints, Jacobian and
  Hessian approximation) handed to IPOPT through CasADi callbacks.

Times: ``setup_s`` is everything before the solver's first iteration (building the
problem, the guess; for CasADi also the symbolic work and ``nlpsol``), ``solve_s`` the
solver call; ``total_s`` their sum (time to solution). Medians over repeats.
CasADi is imported lazily: it is needed only by the peers.
"""

from __future__ import annotations

import gc
import logging
import math
import platform
import resource
import statistics
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from ffplanner.errors import FFPlannerError

_log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
SERIAL_TASK = ROOT / "robots" / "serial_cart" / "task.yaml"


class SerialParams(TypedDict):
    """The serial machine and task: cart mass ``m_c`` [kg], arm masses ``m`` [kg], inertias
    ``I`` [kg m²] and lengths ``l`` [m], spring ``c`` [N m/rad] and damper ``d``
    [N m s/rad], the phases ``pre``, ``motion``, ``post`` [s] and ``rho_inf`` [-]."""

    m_c: float
    m: tuple[float, float, float]
    I: tuple[float, float, float]  # noqa: E741 - the paper's symbol
    l: tuple[float, float, float]  # noqa: E741 - the paper's symbol
    c: float
    d: float
    pre: float
    motion: float
    post: float
    rho_inf: float


#: Table 1 of the paper (SI units) and the task of the paper's §3.1
SERIAL: SerialParams = {
    "m_c": 3.0,
    "m": (6.875, 3.438, 3.438),
    "I": (0.5743, 0.0723, 0.0723),
    "l": (1.0, 0.5, 0.5),
    "c": 50.0,
    "d": 0.25,
    "pre": 0.2,
    "motion": 1.5,
    "post": 0.3,
    "rho_inf": 0.5,
}
EPS_U = 1e-8


@dataclass
class Run:
    """One solver on one configuration: the medians of its repeats and the raw samples."""

    solver: str
    nodes: int
    objective: float
    iterations: int
    converged: bool
    setup_s: float
    solve_s: float
    total_s: float
    repeats: int
    samples_setup_s: list[float] = field(default_factory=list)
    samples_solve_s: list[float] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def per_iteration_s(self) -> float:
        return self.solve_s / max(self.iterations, 1)


def _median_run(solver: str, nodes: int, samples: list[dict[str, Any]]) -> Run:
    setup = [s["setup_s"] for s in samples]
    solve = [s["solve_s"] for s in samples]
    total = [a + b for a, b in zip(setup, solve, strict=True)]
    last = samples[-1]
    return Run(
        solver,
        nodes,
        float(last["objective"]),
        int(last["iterations"]),
        bool(last["converged"]),
        statistics.median(setup),
        statistics.median(solve),
        statistics.median(total),
        len(samples),
        setup,
        solve,
        dict(last.get("extra", {})),
    )


# ------------------------------------------------------------------ ffplanner
def run_ffplanner(nodes: int, task_path: Path = SERIAL_TASK, **_: Any) -> dict[str, Any]:
    """One ffplanner solve (fresh transcription, guess and SQP)."""
    from ffplanner.planner import plan
    from ffplanner.problem.task import load_task

    task = load_task(task_path).override(nodes=nodes, tol=0)
    res = plan(task)
    return {
        "objective": res.objective,
        "iterations": res.iterations,
        "converged": bool(res.converged),
        "setup_s": res.timings["setup_time_s"],
        "solve_s": res.timings["solve_time_s"],
        "extra": {
            "qp_s": res.timings["qp_time_s"],
            "eval_s": res.timings["eval_time_s"],
            "max_servo_error": res.residuals["max_servo_error"],
            "max_abs_u": res.info.max_abs_u,
        },
    }


# ------------------------------------------------------- peer a: CasADi by hand
def serial_reference(t: np.ndarray) -> np.ndarray:
    """Desired outputs (x_cart, tip_x, tip_y) of the paper's §3.1, written out independently."""
    p = SERIAL
    tau = np.clip((t - p["pre"]) / p["motion"], 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    th = math.pi * (1.0 - s)
    return np.stack([-1.0 + 2.0 * s, np.cos(th), -1.5 + np.sin(th)], axis=1)


def _casadi_serial_model(ca):
    """Planar cart + three arms: ``r(q, v, qdd, u)`` and the tip, from the Lagrangian.

    ``q = (x, α1, α2, β)`` with relative angles, arms hanging towards −y at zero;
    absolute angles ``θ1 = α1, θ2 = α1 + α2, θ3 = θ2 + β``; direction ``(sin θ, −cos θ)``.
    """
    p = SERIAL
    q = ca.SX.sym("q", 4)
    v = ca.SX.sym("v", 4)
    qdd = ca.SX.sym("qdd", 4)
    u = ca.SX.sym("u", 3)
    th = [q[1], q[1] + q[2], q[1] + q[2] + q[3]]
    base = ca.vertcat(q[0], 0)
    T = 0.5 * p["m_c"] * v[0] ** 2
    joint = base
    for i in range(3):
        e = ca.vertcat(ca.sin(th[i]), -ca.cos(th[i]))
        com = joint + 0.5 * p["l"][i] * e
        vc = ca.jtimes(com, q, v)
        w = ca.jtimes(th[i], q, v)
        T += 0.5 * p["m"][i] * ca.dot(vc, vc) + 0.5 * p["I"][i] * w**2
        joint = joint + p["l"][i] * e
    tip = joint
    dT_dv = ca.gradient(T, v)
    M = ca.jacobian(dT_dv, v)
    # d/dt(∂T/∂v) − ∂T/∂q + K β + D β̇ − A u
    tau = M @ qdd + ca.jacobian(dT_dv, q) @ v - ca.gradient(T, q)
    spring = ca.vertcat(0, 0, 0, p["c"] * q[3] + p["d"] * v[3])
    r = tau + spring - ca.vertcat(u, 0)
    dyn = ca.Function("dyn", [q, v, qdd, u], [r])
    out = ca.Function("out", [q], [ca.vertcat(q[0], tip)])
    return dyn, out


def _serial_ik_guess(t: np.ndarray, yd: np.ndarray, h: float, dyn) -> np.ndarray:
    """Rigid machine (β = 0) by analytic two-link IK (arm 1: 1 m, arms 2+3: 1 m), the
    elbow on the −x side of the line cart → tip at the start; v, qdd by differences."""
    N = len(t)
    Q = np.zeros((N, 4))
    Q[:, 0] = yd[:, 0]
    rx, ry = yd[:, 1] - yd[:, 0], yd[:, 2]
    d = np.hypot(rx, ry)
    phi = np.arccos(np.clip(d / 2.0, -1.0, 1.0))
    th_r = np.arctan2(rx, -ry)
    Q[:, 1] = th_r - phi
    Q[:, 2] = 2 * phi
    V = np.gradient(Q, h, axis=0, edge_order=2)
    A = np.gradient(V, h, axis=0, edge_order=2)
    U = np.zeros((N, 3))
    for k in range(N):
        U[k] = np.asarray(dyn(Q[k], V[k], A[k], np.zeros(3))).ravel()[:3]
    return np.hstack([Q, V, A, A, U]).ravel()


def _casadi():
    """CasADi, which only the benchmark peers need (the ``bench`` extra)."""
    try:
        import casadi
    except ImportError:
        raise FFPlannerError(
            "the benchmark peers need CasADi (IPOPT): pip install 'ffplanner[bench]'"
        ) from None
    return casadi


def run_casadi_sx(nodes: int, tol: float = 1e-8, constr_viol_tol: float = 1e-10, **_: Any) -> dict[str, Any]:
    """Peer (a): the serial task by hand in CasADi SX, exact Hessian, IPOPT + MUMPS."""
    ca = _casadi()

    t0 = time.perf_counter()
    p = SERIAL
    N = int(nodes)
    T = p["pre"] + p["motion"] + p["post"]
    h = T / (N - 1)
    t = np.linspace(0.0, T, N)
    yd = serial_reference(t)
    r = p["rho_inf"]
    am, af = (2 * r - 1) / (r + 1), r / (r + 1)
    gam = 0.5 + af - am
    bet = (gam + 0.5) ** 2 / 4
    dyn, out = _casadi_serial_model(ca)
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
    G = ca.vertcat(*g)
    nlp: dict[str, Any] = {"x": x, "f": J + Jreg, "g": G}
    opts: dict[str, bool | int | float | str] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": constr_viol_tol,
        "ipopt.linear_solver": "mumps",
        "ipopt.max_iter": 500,
    }
    solver = ca.nlpsol("serial", "ipopt", nlp, opts)
    Jfun = ca.Function("J", [x], [J])
    x0 = _serial_ik_guess(t, yd, h, dyn)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=x0, lbg=0, ubg=0)
    solve = time.perf_counter() - t1
    st = solver.stats()
    xs = np.asarray(sol["x"]).ravel()
    Z = xs.reshape(N, 19)
    gmax = float(np.max(np.abs(np.asarray(sol["g"]).ravel())))
    return {
        "objective": float(Jfun(xs)),
        "iterations": int(st["iter_count"]),
        "converged": bool(st["success"]),
        "setup_s": setup,
        "solve_s": solve,
        "extra": {
            "status": st["return_status"],
            "max_constraint_violation": gmax,
            "max_abs_u": np.abs(Z[:, 16:19]).max(axis=0).tolist(),
            "ipopt_tol": tol,
            "ipopt_constr_viol_tol": constr_viol_tol,
        },
    }


# ------------------------------------------- peer b: ffplanner's NLP in IPOPT
def _callbacks(ca, nlp):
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

    def csc_values(M, ref) -> np.ndarray:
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
    cbs = {
        "f": _CB("f", ins2, [dense(1, 1)], f, (dense(1, n), jac_f)),
        "g": _CB("g", ins2, [dense(m, 1)], g, (spJ, jac_g_only)),
        "grad_f": _CB("grad_f", ins2, [dense(1, 1), dense(n, 1)], grad_f),
        "jac_g": _CB("jac_g", ins2, [dense(m, 1), spJ], jac_g),
        "hess_lag": _CB("hess_lag", ins2 + [(1, 1), (m, 1)], [spH], hess_lag),
    }
    return cbs


def run_ipopt_ffnlp(
    nodes: int, task_path: Path = SERIAL_TASK, tol: float = 1e-8, constr_viol_tol: float = 1e-10, **_: Any
) -> dict[str, Any]:
    """Peer (b): ffplanner's transcription and guess, solved by IPOPT via callbacks."""
    ca = _casadi()

    from ffplanner.problem.task import load_task
    from ffplanner.transcription.guess import rigid_guess
    from ffplanner.transcription.nlp import transcribe

    t0 = time.perf_counter()
    task = load_task(task_path).override(nodes=nodes, tol=0)
    nlp = transcribe(task.problem, task.transcription)
    if not nlp.euclidean or nlp.n_in:
        raise NotImplementedError("the IPOPT callback peer covers Euclidean, equality-only NLPs")
    x0 = rigid_guess(nlp, task.problem.seed)
    cbs = _callbacks(ca, nlp)
    xs = ca.MX.sym("x", nlp.n)
    prob = {"x": xs, "f": cbs["f"](xs, ca.MX(0, 1)), "g": cbs["g"](xs, ca.MX(0, 1))}
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": constr_viol_tol,
        "ipopt.linear_solver": "mumps",
        "ipopt.max_iter": 500,
        "grad_f": cbs["grad_f"],
        "jac_g": cbs["jac_g"],
        "hess_lag": cbs["hess_lag"],
    }
    solver = ca.nlpsol("ffnlp", "ipopt", prob, opts)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=x0, lbg=0, ubg=0)
    solve = time.perf_counter() - t1
    st = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    return {
        "objective": nlp.objective(x, regularized=False),
        "iterations": int(st["iter_count"]),
        "converged": bool(st["success"]),
        "setup_s": setup,
        "solve_s": solve,
        "extra": {
            "status": st["return_status"],
            "max_constraint_violation": float(np.max(np.abs(nlp.constraints(x)))),
            "hessian": nlp.options.hessian,
            "ipopt_tol": tol,
            "ipopt_constr_viol_tol": constr_viol_tol,
        },
    }


SOLVERS: dict[str, Callable[[int], dict[str, Any]]] = {
    "ffplanner": run_ffplanner,
    "casadi_sx": run_casadi_sx,
    "ipopt_ffnlp": run_ipopt_ffnlp,
}


# ----------------------------------------------------------------- harness
def compare_serial(
    nodes: int = 100,
    repeats: int = 5,
    solvers: tuple[str, ...] = ("ffplanner", "casadi_sx", "ipopt_ffnlp"),
    warmup: bool = True,
    progress=None,
) -> list[Run]:
    """The serial task by each solver at ``nodes``; repeats interleaved round-robin so
    that load from other processes hits every solver alike."""
    samples: dict[str, list[dict[str, Any]]] = {s: [] for s in solvers}
    if warmup:
        for s in solvers:
            SOLVERS[s](nodes)
    for r in range(repeats):
        for s in solvers:
            gc.collect()
            samples[s].append(SOLVERS[s](nodes))
            if progress:
                progress(
                    f"serial N={nodes} {s} repeat {r + 1}/{repeats}: solve {samples[s][-1]['solve_s']:.4f} s"
                )
    return [_median_run(s, nodes, samples[s]) for s in solvers]


def peak_memory(fn, *args: Any, **kw: Any) -> tuple[float, Any]:
    """Peak of Python/NumPy-allocated memory [MB] during ``fn(*args)`` (tracemalloc)."""
    gc.collect()
    tracemalloc.start()
    try:
        out = fn(*args, **kw)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20, out


def fit_exponent(x: list[float], y: list[float]) -> float:
    """Least-squares slope of ``log y`` against ``log x``."""
    if len(x) < 2:
        return float("nan")
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def horizon_scaling(
    nodes: tuple[int, ...] = (100, 200, 400, 800, 1600, 3200, 6400),
    repeats: int = 5,
    fit_from: int = 400,
    progress=None,
) -> dict[str, Any]:
    """ffplanner on the serial task (same T) for growing N: time per SQP iteration and
    total, setup, peak memory; the fitted exponents over ``N >= fit_from``."""
    # repeats interleaved over N (round-robin), so a burst of load from other processes
    # spreads over all N instead of bending the fitted exponent
    samples: dict[int, list[dict[str, Any]]] = {N: [] for N in nodes}
    for _ in range(repeats):
        for N in nodes:
            gc.collect()
            samples[N].append(run_ffplanner(N))
    rows = []
    for N in nodes:
        run = _median_run("ffplanner", N, samples[N])
        mem, _ = peak_memory(run_ffplanner, N)
        rows.append(
            {
                **_run_dict(run),
                "peak_memory_mb": mem,
                "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            }
        )
        if progress:
            progress(
                f"horizon N={N}: {run.iterations} it, solve {run.solve_s:.3f} s, "
                f"{run.per_iteration_s * 1e3:.2f} ms/it, peak {mem:.1f} MB"
            )
    fit = [r for r in rows if r["nodes"] >= fit_from]
    xs = [r["nodes"] for r in fit]
    return {
        "rows": rows,
        "fit_from": fit_from,
        "exponent_per_iteration": fit_exponent(xs, [r["per_iteration_s"] for r in fit]),
        "exponent_solve": fit_exponent(xs, [r["solve_s"] for r in fit]),
        "exponent_total": fit_exponent(xs, [r["total_s"] for r in fit]),
        "exponent_memory": fit_exponent(xs, [r["peak_memory_mb"] for r in fit]),
    }


def run_flexible(segments: int, nodes: int = 100, folder: Path | None = None, **_: Any) -> dict[str, Any]:
    """One ffplanner solve of the generated ``segments``-segment flexible link."""
    import tempfile

    from ffplanner.model.flexible import write_flexible_link
    from ffplanner.planner import plan
    from ffplanner.problem.task import load_task

    with tempfile.TemporaryDirectory() as tmp:
        task_path = write_flexible_link(folder or Path(tmp), segments, nodes=nodes)
        task = load_task(task_path).override(tol=0)
        res = plan(task)
    return {
        "objective": res.objective,
        "iterations": res.iterations,
        "converged": bool(res.converged),
        "setup_s": res.timings["setup_time_s"],
        "solve_s": res.timings["solve_time_s"],
        "extra": {
            "qp_s": res.timings["qp_time_s"],
            "eval_s": res.timings["eval_time_s"],
            "dof": segments + 1,
            "max_servo_error": res.residuals["max_servo_error"],
        },
    }


def dof_scaling(
    segments: tuple[int, ...] = (2, 4, 8, 16, 32), nodes: int = 100, repeats: int = 5, progress=None
) -> dict[str, Any]:
    """Flexible link with ``n`` segments (``n + 1`` DOF) at fixed N: time per iteration."""
    samples: dict[int, list[dict[str, Any]]] = {n: [] for n in segments}
    for _ in range(repeats):  # interleaved, as in horizon_scaling
        for n in segments:
            gc.collect()
            samples[n].append(run_flexible(n, nodes))
    rows = []
    for n in segments:
        run = _median_run("ffplanner", nodes, samples[n])
        rows.append({**_run_dict(run), "segments": n, "dof": n + 1})
        if progress:
            progress(
                f"dof n={n}: {run.iterations} it, solve {run.solve_s:.3f} s, "
                f"{run.per_iteration_s * 1e3:.2f} ms/it"
            )
    xs = [r["dof"] for r in rows]
    return {
        "rows": rows,
        "nodes": nodes,
        "exponent_per_iteration": fit_exponent(xs, [r["per_iteration_s"] for r in rows]),
    }


def _run_dict(run: Run) -> dict[str, Any]:
    d = asdict(run)
    d["per_iteration_s"] = run.per_iteration_s
    return d


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("ffplanner", "pin", "proxsuite", "casadi", "numpy", "scipy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "missing"
    return out


@dataclass
class BenchConfig:
    """What ``ffplanner bench`` runs."""

    serial_nodes: int = 100
    serial_repeats: int = 9  # N = 100 is cheap: more repeats steady the median on a shared machine
    repeats: int = 5
    solvers: tuple[str, ...] = ("ffplanner", "casadi_sx", "ipopt_ffnlp")
    peer_nodes: tuple[int, ...] = (400, 1600)
    peer_repeats: int = 5
    horizon_nodes: tuple[int, ...] = (100, 200, 400, 800, 1600, 3200, 6400)
    fit_from: int = 400
    dof_segments: tuple[int, ...] = (2, 4, 8, 16, 32)
    dof_nodes: int = 100
    dof_repeats: int = 5

    @classmethod
    def smoke(cls) -> BenchConfig:
        """A tiny configuration that keeps the benchmark working (CI)."""
        return cls(
            serial_nodes=20,
            serial_repeats=1,
            repeats=1,
            peer_nodes=(),
            peer_repeats=1,
            horizon_nodes=(20, 40),
            fit_from=20,
            dof_segments=(2, 3),
            dof_nodes=20,
            dof_repeats=1,
        )


def ratios(runs: list[Run], ref: str = "ffplanner") -> dict[str, dict[str, float]]:
    """``peer / ffplanner`` for the solve and the total time."""
    base = next(r for r in runs if r.solver == ref)
    return {
        r.solver: {
            "solve": r.solve_s / base.solve_s,
            "total": r.total_s / base.total_s,
            "objective_rel_diff": abs(r.objective - base.objective) / abs(base.objective),
        }
        for r in runs
    }


def run_benchmarks(
    cfg: BenchConfig, sections: tuple[str, ...] = ("serial", "peers", "horizon", "dof"), progress=None
) -> dict[str, Any]:
    """Run the configured benchmarks; the JSON-ready report."""
    t0 = time.perf_counter()
    rep: dict[str, Any] = {
        "config": asdict(cfg),
        "versions": _versions(),
        "machine": {"platform": platform.platform(), "cpus": _cpus()},
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if "serial" in sections:
        runs = compare_serial(cfg.serial_nodes, cfg.serial_repeats, cfg.solvers, progress=progress)
        rep["serial"] = {
            "nodes": cfg.serial_nodes,
            "runs": [_run_dict(r) for r in runs],
            "ratios": ratios(runs),
        }
    if "peers" in sections and cfg.peer_nodes:
        rep["peers"] = []
        for N in cfg.peer_nodes:
            runs = compare_serial(N, cfg.peer_repeats, cfg.solvers, warmup=False, progress=progress)
            rep["peers"].append({"nodes": N, "runs": [_run_dict(r) for r in runs], "ratios": ratios(runs)})
    if "horizon" in sections:
        rep["horizon"] = horizon_scaling(cfg.horizon_nodes, cfg.repeats, cfg.fit_from, progress=progress)
    if "dof" in sections:
        rep["dof"] = dof_scaling(cfg.dof_segments, cfg.dof_nodes, cfg.dof_repeats, progress=progress)
    rep["wall_time_s"] = time.perf_counter() - t0
    return rep


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


# ---------------------------------------------------------------- Markdown
_NAMES = {
    "ffplanner": "ffplanner (SQP, basis QP)",
    "casadi_sx": "peer a: CasADi SX by hand + IPOPT",
    "ipopt_ffnlp": "peer b: ffplanner NLP + IPOPT",
}


def _ms(x: float) -> str:
    return f"{x * 1e3:.1f}" if x < 10 else f"{x * 1e3:.0f}"


def _share(row: dict[str, Any], key: str) -> str:
    """Share of the solve time spent in ``key`` (QP or evaluations), last sample."""
    val = row.get("extra", {}).get(key)
    samples = row.get("samples_solve_s") or [row["solve_s"]]
    if val is None or not samples[-1] > 0:
        return "–"
    return f"{100 * val / samples[-1]:.0f} %"


def markdown(rep: dict[str, Any]) -> str:
    """Markdown tables of a report (the README's performance table)."""
    out: list[str] = []
    groups = []
    if "serial" in rep:
        groups.append(rep["serial"])
    groups += rep.get("peers", [])
    if groups:
        out += [
            "| N | solver | J | iterations | solve [ms] | setup [ms] | total [ms] | "
            "solve / ffplanner | total / ffplanner |",
            "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for grp in groups:
            for r in grp["runs"]:
                ra = grp["ratios"][r["solver"]]
                flag = "" if r["converged"] else " (not converged)"
                out.append(
                    f"| {grp['nodes']} | {_NAMES.get(r['solver'], r['solver'])}{flag} | "
                    f"{r['objective']:.6f} | {r['iterations']} | {_ms(r['solve_s'])} | "
                    f"{_ms(r['setup_s'])} | {_ms(r['total_s'])} | "
                    f"{ra['solve']:.2f} | {ra['total']:.2f} |"
                )
        out.append("")
    if "horizon" in rep:
        hz = rep["horizon"]
        out += [
            "| N | iterations | J | solve [ms] | per iteration [ms] | of which QP | "
            "of which evaluations | setup [ms] | total [ms] | peak memory [MB] |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in hz["rows"]:
            out.append(
                f"| {r['nodes']} | {r['iterations']} | {r['objective']:.6f} | "
                f"{_ms(r['solve_s'])} | {r['per_iteration_s'] * 1e3:.2f} | "
                f"{_share(r, 'qp_s')} | {_share(r, 'eval_s')} | "
                f"{_ms(r['setup_s'])} | {_ms(r['total_s'])} | {r['peak_memory_mb']:.1f} |"
            )
        out += [
            "",
            f"Fitted exponents over N ≥ {hz['fit_from']}: time per iteration "
            f"{hz['exponent_per_iteration']:.3f}, solve {hz['exponent_solve']:.3f}, "
            f"total {hz['exponent_total']:.3f}, peak memory {hz['exponent_memory']:.3f}.",
            "",
        ]
    if "dof" in rep:
        dof = rep["dof"]
        out += [
            "| segments n | DOF | iterations | J | solve [ms] | per iteration [ms] | "
            "of which QP | of which evaluations | setup [ms] |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in dof["rows"]:
            out.append(
                f"| {r['segments']} | {r['dof']} | {r['iterations']} | "
                f"{r['objective']:.4e} | {_ms(r['solve_s'])} | "
                f"{r['per_iteration_s'] * 1e3:.2f} | {_share(r, 'qp_s')} | "
                f"{_share(r, 'eval_s')} | {_ms(r['setup_s'])} |"
            )
        out += [
            "",
            f"Flexible link at N = {dof['nodes']}: fitted exponent of the time per "
            f"iteration in the DOF: {dof['exponent_per_iteration']:.2f}.",
            "",
        ]
    return "\n".join(out)
