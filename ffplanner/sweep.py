"""Parameter studies: a grid of plans, each solved as one Dask task.

A sweep takes a task file and named parameters with lists of values, forms their
Cartesian product and solves every case on a Dask cluster (a small
``LocalCluster`` by default, or an existing scheduler). Every case becomes one row
of the table — a case that does not converge or raises is a row with its status and
error message, never a crash of the sweep.

Parameters (see :func:`valid_parameters`): ``nodes`` (N), ``rho_inf`` (ρ∞),
``max_iterations`` (SQP iteration cap), ``control_regularization`` (ε),
``formulation`` (``minimal`` or ``absolute``), ``stabilized`` (``true``/``false``: the
stabilized index-2 servo constraints), and for each
passive joint ``j``: ``stiffness.j`` [N m/rad or N/m], ``damping.j`` [N m s/rad or
N s/m], ``rest.j`` [rad or m]. Changing passive data rebuilds the :class:`System`.

The sweep folder holds ``sweep.csv`` (one row per case), ``sweep.json`` (the
definition and the rows), ``sweep.png`` (passive coordinates and controls of all
converged cases overlaid) and ``cases/case_NNN/`` (a run folder per case, whose
metadata records the task and the overrides so ``ffplanner replay`` can rebuild the
exact system). The folder is written under a temporary name and renamed at the end.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ffplanner.errors import ConfigError, FFPlannerError
from ffplanner.problem.parameters import (
    apply_parameters,
    expand,
    validate,
)

_log = logging.getLogger(__name__)


# ------------------------------------------------------------------- one case
@dataclass
class CaseOutcome:
    """What a worker sends back: the table row and the result (``None`` if the case
    raised before a result existed)."""

    row: dict[str, Any]
    result: Any = None


def run_case(task_path: str, values: dict[str, Any], with_replay: bool = False) -> CaseOutcome:
    """Solve one case (runs on a Dask worker). Never raises for a failing case: the
    row's ``status`` is the SQP status, or ``error`` with the exception in ``error``."""
    from ffplanner.planner import plan
    from ffplanner.problem.task import load_task

    t0 = time.perf_counter()
    row: dict[str, Any] = dict(values)
    row.update(
        status="error",
        converged=False,
        objective=math.nan,
        iterations=0,
        setup_time_s=math.nan,
        solve_time_s=math.nan,
        wall_time_s=math.nan,
        max_abs_beta=math.nan,
        max_servo_error=math.nan,
        error="",
    )
    result = None
    try:
        task = apply_parameters(load_task(task_path), values)
        result = plan(task)
        row.update(
            status=result.status.value,
            converged=result.converged,
            objective=result.objective,
            iterations=result.iterations,
            setup_time_s=result.timings.get("setup_time_s", math.nan),
            solve_time_s=result.timings.get("solve_time_s", math.nan),
            max_abs_beta=float(np.abs(result.beta).max()) if result.beta.size else 0.0,
            max_servo_error=result.residuals.get("max_servo_error", math.nan),
        )
        for name, val in zip(result.actuator_names, np.abs(result.u).max(axis=0), strict=True):
            row[f"max_abs_u.{name}"] = float(val)
        result.info.task = str(Path(task_path).resolve())
        result.info.overrides = dict(values)
        if with_replay and result.converged:
            from ffplanner.analysis.replay import ReplayOptions, replay

            rep = replay(
                result,
                task.problem.system,
                ReplayOptions(samples_per_interval=4),
                reference=task.problem.reference,
            )
            for name, s in rep.stats["outputs"].items():
                row[f"replay_max.{name}"] = s["max"]
                row[f"replay_rms.{name}"] = s["rms"]
    except Exception as exc:  # a failing case is a row, whatever it raised
        row["error"] = f"{type(exc).__name__}: {exc}"
        if result is not None:  # e.g. the replay failed after a solve
            row["status"] = f"{row['status']}+replay_error"
        _log.info("case %s failed: %s", values, row["error"])
    row["wall_time_s"] = time.perf_counter() - t0
    return CaseOutcome(row, result)


# --------------------------------------------------------------------- sweeps
@dataclass
class SweepResult:
    """All rows (in case order) and results (``None`` where a case raised)."""

    task: str
    params: dict[str, list]
    rows: list[dict[str, Any]]
    results: list[Any] = field(default_factory=list)
    wall_time_s: float = 0.0
    scheduler: str = ""

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if not r["converged"]]

    def columns(self) -> list[str]:
        cols = ["case"] + list(self.params)
        for r in self.rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        return cols


def connect(scheduler: str | None = None, workers: int = 2, processes: bool = True, timeout: float = 5.0):
    """A Dask client: on ``scheduler`` (``tcp://host:port``) or on a fresh LocalCluster.

    Returns ``(client, cluster_or_None)``; close both when done.

    Raises:
        FFPlannerError: the scheduler cannot be reached within ``timeout`` seconds.
    """
    from dask.distributed import Client, LocalCluster

    if scheduler:
        _probe(scheduler, timeout)
        try:
            return Client(scheduler, timeout=f"{timeout}s"), None
        except ValueError as exc:
            raise ConfigError(
                f"got '{scheduler}' ({exc})",
                field="--scheduler",
                expected="a Dask scheduler address such as tcp://host:8786",
            ) from None
        except (OSError, TimeoutError) as exc:
            raise FFPlannerError(
                f"--scheduler: cannot reach the Dask scheduler at '{scheduler}' within "
                f"{timeout:g} s ({type(exc).__name__}: {exc}); start one with "
                "'dask scheduler' or leave out --scheduler to use a LocalCluster"
            ) from None
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ConfigError(f"got {workers!r}", field="--workers", expected="an integer >= 1")
    cluster = LocalCluster(
        n_workers=int(workers),
        threads_per_worker=1,
        processes=processes,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def _probe(scheduler: str, timeout: float) -> None:
    """Connect to ``scheduler`` and ask its identity, all within ``timeout`` seconds.

    ``Client(address, timeout=...)`` bounds the TCP connect but not the Dask handshake:
    at an address that accepts connections and never answers (another service, a
    stalled process) it waited forever. Here one deadline covers connect, handshake and
    the identity reply.

    Raises:
        ConfigError: a malformed address. FFPlannerError: nothing answering as a Dask
            scheduler within ``timeout``.
    """
    import asyncio

    from distributed.comm import connect as comm_connect

    if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
        raise ConfigError(f"got {timeout!r}", field="--timeout", expected="a number of seconds > 0")

    async def identity():
        comm = await comm_connect(scheduler, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), timeout))
    except ValueError as exc:
        raise ConfigError(
            f"got '{scheduler}' ({exc})",
            field="--scheduler",
            expected="a Dask scheduler address such as tcp://host:8786",
        ) from None
    except (OSError, TimeoutError, EOFError) as exc:
        raise FFPlannerError(
            f"--scheduler: cannot reach the Dask scheduler at '{scheduler}' within {timeout:g} "
            f"s ({type(exc).__name__}: {str(exc)[:120] or 'no answer to the handshake'}); "
            "start one with "
            "'dask scheduler' or leave out --scheduler to use a LocalCluster"
        ) from None
    except Exception as exc:  # a comm error of another kind: still not a scheduler
        raise FFPlannerError(
            f"--scheduler: '{scheduler}' did not answer as a Dask scheduler "
            f"({type(exc).__name__}: {str(exc)[:120]})"
        ) from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise FFPlannerError(
            f"--scheduler: '{scheduler}' answered, but not as a Dask scheduler (identity {str(reply)[:80]!r})"
        )


def sweep(
    task_path: str | Path,
    params: dict[str, list],
    *,
    scheduler: str | None = None,
    workers: int = 2,
    processes: bool = True,
    with_replay: bool = False,
    timeout: float = 5.0,
    progress=None,
) -> SweepResult:
    """Solve the grid of ``params`` for the task file ``task_path`` on Dask.

    Args:
        params: ``{name: [values...]}``; see :func:`valid_parameters`.
        scheduler: address of an existing scheduler; ``None`` starts a LocalCluster of
            ``workers`` single-threaded workers (``processes=False``: threads).
        with_replay: also replay each converged case (adds ``replay_max.<output>``).
        progress: ``callback(done, total, row)`` as cases finish.

    Raises:
        UnknownNameError, ConfigError: bad parameters (before any work starts).
        FFPlannerError: unreachable scheduler.
    """
    from dask.distributed import as_completed

    from ffplanner.problem.task import load_task

    t0 = time.perf_counter()
    task_path = str(Path(task_path).resolve())
    params = validate(load_task(task_path), params)
    cases = expand(params)
    client, cluster = connect(scheduler, workers, processes, timeout)
    try:
        futures = [client.submit(run_case, task_path, case, with_replay, pure=False) for case in cases]
        index = {f.key: i for i, f in enumerate(futures)}
        rows: list[dict[str, Any] | None] = [None] * len(cases)
        results: list[Any] = [None] * len(cases)
        done = 0
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                out = fut.result()
                row, res = out.row, out.result
            except Exception as exc:  # the worker itself died
                row = dict(
                    cases[i], status="worker_error", converged=False, error=f"{type(exc).__name__}: {exc}"
                )
                res = None
            row = {"case": f"case_{i:03d}", **row}
            rows[i], results[i] = row, res
            done += 1
            if progress is not None:
                progress(done, len(cases), row)
        address = client.scheduler.address if client.scheduler else ""
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    # every future completed (an exception is a row of its own), so no row is left None
    filled = [r for r in rows if r is not None]
    assert len(filled) == len(rows)
    return SweepResult(
        task_path, params, filled, results, time.perf_counter() - t0, scheduler or f"LocalCluster({address})"
    )


def _label(row: dict[str, Any], names: list[str]) -> str:
    return ", ".join(
        f"{n}={row[n]:g}" if isinstance(row[n], (int, float)) else f"{n}={row[n]}" for n in names
    )


def write_sweep(out_dir: str | Path, sw: SweepResult, plot: bool = True, case_folders: bool = True) -> Path:
    """Write the sweep folder atomically (see the module docstring): ``out_dir`` must be
    new or an ffplanner sweep folder (:func:`ffplanner.run.runfolder.check_target`)."""
    from ffplanner.run.result import atomic_folder, jsonable, write_run

    out_dir = Path(out_dir)
    with atomic_folder(out_dir, kind="sweep") as tmp:
        cols = sw.columns()
        with open(tmp / "sweep.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols, restval="")
            w.writeheader()
            for r in sw.rows:
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
        doc = {
            "task": sw.task,
            "params": sw.params,
            "scheduler": sw.scheduler,
            "wall_time_s": sw.wall_time_s,
            "rows": sw.rows,
        }
        (tmp / "sweep.json").write_text(json.dumps(jsonable(doc), indent=1) + "\n")
        if case_folders:
            for row, res in zip(sw.rows, sw.results, strict=True):
                if res is not None:
                    write_run(res, tmp / "cases" / row["case"])
        if plot:
            plot_overlay(sw, tmp / "sweep.png")
    return out_dir


def plot_overlay(sw: SweepResult, path: str | Path) -> None:
    """Passive coordinates and controls over time, one line per converged case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    good = [
        (r, res) for r, res in zip(sw.rows, sw.results, strict=True) if res is not None and r["converged"]
    ]
    names = list(sw.params)
    if not good:
        fig, ax = plt.subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "no case converged", ha="center", va="center")
        ax.set_axis_off()
        fig.savefig(path, dpi=100, format="png")
        plt.close(fig)
        return
    first = good[0][1]
    panels = [("beta", i, f"{n} [rad]") for i, n in enumerate(first.passive_names)]
    panels += [("u", i, f"{n} control [N or N m]") for i, n in enumerate(first.actuator_names)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels)), sharex=True, squeeze=False)
    for ax, (kind, i, ylabel) in zip(axes[:, 0], panels, strict=True):
        for row, res in good:
            data = res.beta[:, i] if kind == "beta" else res.u[:, i]
            ax.plot(res.t, data, lw=1.2, label=_label(row, names))
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(True, alpha=0.3)
        pre, post = first.info.pre, first.info.post
        T = float(first.t[-1])
        ax.axvspan(0, pre, color="0.9")
        ax.axvspan(T - post, T, color="0.9")
    axes[-1, 0].set_xlabel("t [s] (pre/post-actuation shaded)")
    nfail = len(sw.rows) - len(good)
    fig.suptitle(
        f"Sweep over {', '.join(names)}" + (f" ({nfail} case(s) failed, not drawn)" if nfail else "")
    )
    handles, labels = axes[0, 0].get_legend_handles_labels()
    ncol = 3
    legend_rows = -(-len(labels) // ncol)
    bottom = min(0.4, 0.012 * (legend_rows + 1) * 8 / len(panels) + 0.02)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, bottom, 1, 0.97))
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
