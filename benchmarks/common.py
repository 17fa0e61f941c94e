"""What every benchmark shares: the serial task written out independently, the records
of a measurement (one sample, the medians of a run), fits and the environment.

The serial machine here is derived by hand (planar Lagrangian of the cart and three
arms, Table 1 of Bastos, Seifried & Brüls 2013) so that the CasADi and acados peers
check ffplanner's Pinocchio model instead of reusing it.
"""

from __future__ import annotations

import gc
import math
import os
import platform
import statistics
import tracemalloc
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from ffplanner.run.run_info import package_versions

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


#: Table 1 of the paper (SI units) and the task of its §3.1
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
#: the control regularization ε of ``ε Σ h ‖u‖²`` (the task file's ``regularization``)
EPS_U = 1e-8


# ------------------------------------------------------------------ records
@dataclass
class Sample:
    """One solve: ``setup_s`` is the per-solve work before the solver's first iteration
    (the guess, ffplanner's transcription), ``solve_s`` the solver call [s]."""

    objective: float
    iterations: int
    converged: bool
    setup_s: float
    solve_s: float
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Run:
    """One solver on one configuration: medians of the repeats and the raw samples.

    ``build_s`` is the one-time work a solver reuses over solves (code generation and
    compilation, ``nlpsol``) [s]; ``total_s`` the median of ``setup + solve`` over the
    repeats (a repeated solve); ``scratch_s`` the build plus the first solve after it
    (a single solve from scratch)."""

    solver: str
    nodes: int
    objective: float
    iterations: int
    converged: bool
    setup_s: float
    solve_s: float
    total_s: float
    repeats: int
    build_s: float = 0.0
    scratch_s: float = math.nan
    samples_setup_s: list[float] = field(default_factory=list)
    samples_solve_s: list[float] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def per_iteration_s(self) -> float:
        return self.solve_s / max(self.iterations, 1)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["per_iteration_s"] = self.per_iteration_s
        return d


def median_run(
    solver: str,
    nodes: int,
    samples: list[Sample],
    build: dict[str, float] | None = None,
    first: Sample | None = None,
) -> Run:
    """The medians of ``samples``; ``build`` the one-time timings, ``first`` the solve
    right after the build (for the from-scratch figure)."""
    setup = [s.setup_s for s in samples]
    solve = [s.solve_s for s in samples]
    total = [a + b for a, b in zip(setup, solve, strict=True)]
    last = samples[-1]
    build = dict(build or {})
    build_s = float(build.pop("build_s", 0.0))
    scratch = build_s + first.setup_s + first.solve_s if first is not None else math.nan
    return Run(
        solver,
        nodes,
        float(last.objective),
        int(last.iterations),
        all(s.converged for s in samples),
        statistics.median(setup),
        statistics.median(solve),
        statistics.median(total),
        len(samples),
        build_s,
        scratch,
        setup,
        solve,
        {**last.extra, **build},
    )


# ------------------------------------------------------------- serial task
def serial_grid(nodes: int) -> tuple[np.ndarray, float]:
    """The task's uniform grid ``t`` [s] over ``pre + motion + post`` and its step ``h`` [s]."""
    p = SERIAL
    T = p["pre"] + p["motion"] + p["post"]
    h = T / (nodes - 1)
    return np.linspace(0.0, T, nodes), h


def serial_reference(t: np.ndarray) -> np.ndarray:
    """Desired outputs (x_cart, tip_x, tip_y) [m] of the paper's §3.1, written out independently."""
    p = SERIAL
    tau = np.clip((np.asarray(t) - p["pre"]) / p["motion"], 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    th = math.pi * (1.0 - s)
    return np.stack([-1.0 + 2.0 * s, np.cos(th), -1.5 + np.sin(th)], axis=-1)


def generalized_alpha(rho_inf: float) -> tuple[float, float, float, float]:
    """Chung–Hulbert ``(α_m, α_f, γ, β)`` for the spectral radius ``ρ∞``."""
    am = (2 * rho_inf - 1) / (rho_inf + 1)
    af = rho_inf / (rho_inf + 1)
    gam = 0.5 + af - am
    return am, af, gam, (gam + 0.5) ** 2 / 4


def serial_objective(beta: np.ndarray, h: float) -> float:
    """``J = Σ_{k<N} h β_k²`` (the task's objective, without the ε term)."""
    beta = np.asarray(beta).ravel()
    return float(h * np.sum(beta[:-1] ** 2))


def casadi_serial_model(ca: Any) -> tuple[Any, Any]:
    """Planar cart + three arms: ``dyn(q, v, qdd, u)`` (4 residuals, N or N m) and
    ``out(q)`` = (x_cart, tip_x, tip_y) [m], from the Lagrangian.

    ``q = (x, α1, α2, β)`` with relative angles, arms hanging towards −y at zero;
    absolute angles ``θ1 = α1, θ2 = α1 + α2, θ3 = θ2 + β``; direction ``(sin θ, −cos θ)``.
    """
    p = SERIAL
    q = ca.SX.sym("q", 4)
    v = ca.SX.sym("v", 4)
    qdd = ca.SX.sym("qdd", 4)
    u = ca.SX.sym("u", 3)
    th = [q[1], q[1] + q[2], q[1] + q[2] + q[3]]
    T = 0.5 * p["m_c"] * v[0] ** 2
    joint = ca.vertcat(q[0], 0)
    for i in range(3):
        e = ca.vertcat(ca.sin(th[i]), -ca.cos(th[i]))
        com = joint + 0.5 * p["l"][i] * e
        vc = ca.jtimes(com, q, v)
        w = ca.jtimes(th[i], q, v)
        T += 0.5 * p["m"][i] * ca.dot(vc, vc) + 0.5 * p["I"][i] * w**2
        joint = joint + p["l"][i] * e
    dT_dv = ca.gradient(T, v)
    M = ca.jacobian(dT_dv, v)
    # d/dt(∂T/∂v) − ∂T/∂q + K β + D β̇ − A u
    tau = M @ qdd + ca.jacobian(dT_dv, q) @ v - ca.gradient(T, q)
    spring = ca.vertcat(0, 0, 0, p["c"] * q[3] + p["d"] * v[3])
    r = tau + spring - ca.vertcat(u, 0)
    return ca.Function("dyn", [q, v, qdd, u], [r]), ca.Function("out", [q], [ca.vertcat(q[0], joint)])


def serial_ik_guess(t: np.ndarray, yd: np.ndarray, h: float, dyn: Any) -> np.ndarray:
    """Rigid machine (β = 0) by analytic two-link IK (arm 1: 1 m, arms 2+3: 1 m), the
    elbow on the −x side of the line cart → tip at the start; v, qdd by differences.
    Per node ``(q, v, qdd, a = qdd, u)``, shape (N, 19)."""
    N = len(t)
    Q = np.zeros((N, 4))
    Q[:, 0] = yd[:, 0]
    rx, ry = yd[:, 1] - yd[:, 0], yd[:, 2]
    d = np.hypot(rx, ry)
    phi = np.arccos(np.clip(d / 2.0, -1.0, 1.0))
    Q[:, 1] = np.arctan2(rx, -ry) - phi
    Q[:, 2] = 2 * phi
    V = np.gradient(Q, h, axis=0, edge_order=2)
    A = np.gradient(V, h, axis=0, edge_order=2)
    U = np.zeros((N, 3))
    for k in range(N):
        U[k] = np.asarray(dyn(Q[k], V[k], A[k], np.zeros(3))).ravel()[:3]
    return np.hstack([Q, V, A, A, U])


# -------------------------------------------------------------- measuring
def peak_memory(fn: Callable[..., Any], *args: Any, **kw: Any) -> tuple[float, Any]:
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


def versions() -> dict[str, str]:
    """Versions of Python and of the packages the benchmarks use."""
    # the packages every run records, plus the peers' ("unknown": not installed)
    return {"python": platform.python_version(), **package_versions(("casadi", "comma-deps-acados"))}


def machine() -> dict[str, Any]:
    """Platform, usable cores and the load average when the run started."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return {"platform": platform.platform(), "cpus": cpus, "load_average": list(os.getloadavg())}
