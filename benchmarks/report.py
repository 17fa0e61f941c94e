"""Markdown tables of a benchmark report (the JSON written by ``python3 -m benchmarks``)."""

from __future__ import annotations

import math
from typing import Any

#: how each solver is named in the tables
NAMES = {
    "ffplanner": "ffplanner (SQP, basis QP)",
    "acados": "acados SQP + HPIPM (generated C)",
    "casadi_sx": "CasADi SX by hand + IPOPT",
    "ipopt_ffnlp": "ffplanner's NLP + IPOPT",
}


def ms(x: float) -> str:
    """Seconds as milliseconds, 3 significant digits or whole."""
    if not math.isfinite(x):
        return "–"
    return f"{x * 1e3:.1f}" if x < 10 else f"{x * 1e3:.0f}"


def seconds(x: float) -> str:
    return "–" if not (math.isfinite(x) and x > 0) else f"{x:.2f}"


def _share(row: dict[str, Any], key: str) -> str:
    """Share of the solve time spent in ``key`` (QP or evaluations), last sample."""
    val = row.get("extra", {}).get(key)
    samples = row.get("samples_solve_s") or [row["solve_s"]]
    if val is None or not samples[-1] > 0:
        return "–"
    return f"{100 * val / samples[-1]:.0f} %"


def ordered(grp: dict[str, Any]) -> list[dict[str, Any]]:
    """ffplanner first, then the peers from the fastest repeated solve on."""
    runs = grp["runs"]
    ff = [r for r in runs if r["solver"] == "ffplanner"]
    others = sorted((r for r in runs if r["solver"] != "ffplanner"), key=lambda r: r["total_s"])
    return ff + others


def peers_table(groups: list[dict[str, Any]]) -> str:
    """One table over the grid sizes: J, iterations, the three times and their ratios."""
    out = [
        "| N | solver | J | iterations | solve [ms] | repeated solve [ms] | build, once [s] | "
        "from scratch [ms] | solve / ffplanner | repeated / ffplanner | from scratch / ffplanner |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for grp in groups:
        for r in ordered(grp):
            ra = grp["ratios"][r["solver"]]
            flag = "" if r["converged"] else " (**not converged**)"
            scratch = f"{ra['scratch']:.2f}"
            if ra.get("setup_dominated") and r["solver"] != "ffplanner":
                scratch += " (setup-dominated)"
            out.append(
                f"| {grp['nodes']} | {NAMES.get(r['solver'], r['solver'])}{flag} | "
                f"{r['objective']:.9f} | {r['iterations']} | {ms(r['solve_s'])} | "
                f"{ms(r['total_s'])} | {seconds(r.get('build_s', 0.0))} | "
                f"{ms(r.get('scratch_s', math.nan))} | "
                f"{ra['solve']:.2f} | {ra['total']:.2f} | {scratch} |"
            )
    return "\n".join(out) + "\n"


def horizon_table(hz: dict[str, Any]) -> str:
    out = [
        "| N | iterations | J | solve [ms] | per iteration [ms] | of which QP | "
        "of which evaluations | setup [ms] | total [ms] | peak memory [MB] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in hz["rows"]:
        out.append(
            f"| {r['nodes']} | {r['iterations']} | {r['objective']:.6f} | "
            f"{ms(r['solve_s'])} | {r['per_iteration_s'] * 1e3:.2f} | "
            f"{_share(r, 'qp_s')} | {_share(r, 'eval_s')} | "
            f"{ms(r['setup_s'])} | {ms(r['total_s'])} | {r['peak_memory_mb']:.1f} |"
        )
    out += [
        "",
        f"Fitted exponents over N ≥ {hz['fit_from']}: time per iteration "
        f"{hz['exponent_per_iteration']:.3f}, solve {hz['exponent_solve']:.3f}, "
        f"total {hz['exponent_total']:.3f}, peak memory {hz['exponent_memory']:.3f}.",
    ]
    return "\n".join(out) + "\n"


def dof_table(dof: dict[str, Any]) -> str:
    out = [
        "| segments n | DOF | iterations | J | solve [ms] | per iteration [ms] | "
        "of which QP | of which evaluations | setup [ms] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in dof["rows"]:
        out.append(
            f"| {r['segments']} | {r['dof']} | {r['iterations']} | "
            f"{r['objective']:.4e} | {ms(r['solve_s'])} | "
            f"{r['per_iteration_s'] * 1e3:.2f} | {_share(r, 'qp_s')} | "
            f"{_share(r, 'eval_s')} | {ms(r['setup_s'])} |"
        )
    target = dof.get("exponent_per_iteration_target", math.nan)
    out += [
        "",
        f"Flexible link at N = {dof['nodes']}: fitted exponent of the time per "
        f"iteration in the DOF: {dof['exponent_per_iteration']:.2f} over all rows"
        + (f", {target:.2f} over n ≥ {dof['target_from_segments']}." if math.isfinite(target) else "."),
    ]
    return "\n".join(out) + "\n"


def _estimate(row: dict[str, Any]) -> str:
    est = row["estimated_output_error"]
    return ", ".join(f"{k} {v:.1e}" for k, v in est.items()) or "–"


def robots_table(robots: list[dict[str, Any]]) -> str:
    """The real-robot cases: the default plan (levels, wall time) and the final grid's
    cold solve (median)."""
    out = [
        "| task | status | nodes: levels | grid | estimate | plan, wall [s] | of which solves [s] | "
        "final grid: solve [ms] | iterations | per iteration [ms] |",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in robots:
        fg = r["final_grid"]
        levels = " → ".join(str(lv["nodes"]) for lv in r["levels"]) or str(r["nodes"])
        flag = "" if fg["converged"] else " (**not converged**)"
        out.append(
            f"| {r['name']} | {r['status']} | {levels} (final {r['nodes']}) | {r['grid'] or '–'} | "
            f"{_estimate(r)} | {r['plan_wall_s']:.1f} | {r['levels_solve_s']:.1f} | "
            f"{ms(fg['solve_s'])}{flag} | {fg['iterations']} | {fg['per_iteration_s'] * 1e3:.2f} |"
        )
    return "\n".join(out) + "\n"


def markdown(rep: dict[str, Any]) -> str:
    """All tables of a report, with the peers that were skipped and why."""
    out: list[str] = []
    if rep.get("peers"):
        out.append(peers_table(rep["peers"]))
    for name, reason in rep.get("skipped", {}).items():
        out.append(f"- skipped {NAMES.get(name, name)}: {reason}")
    if rep.get("skipped"):
        out.append("")
    if "horizon" in rep:
        out.append(horizon_table(rep["horizon"]))
    if "dof" in rep:
        out.append(dof_table(rep["dof"]))
    if rep.get("robots"):
        out.append(robots_table(rep["robots"]))
    return "\n".join(out)
