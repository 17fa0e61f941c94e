"""Write docs/performance.md (method, targets, tables, reading) from a JSON report, and
the targets table into README.md (between its ``bench:targets`` markers).

    python3 -m benchmarks docs benchmarks/results/bench.json [docs/performance.md]

With an explicit output file the README is left alone. Every file is written whole
(temporary name, then renamed).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from benchmarks.report import NAMES, dof_table, horizon_table, peers_table, robots_table

HERE = Path(__file__).resolve().parent
HEAD = HERE / "performance_head.md"
TAIL = HERE / "performance_tail.md"
ROOT = HERE.parent
MARKERS = ("<!-- bench:targets:start -->", "<!-- bench:targets:end -->")


def _runs(grp: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {r["solver"]: r for r in grp["runs"]}


def _at(rep: dict[str, Any], nodes: int) -> dict[str, Any] | None:
    return next((g for g in rep.get("peers", []) if g["nodes"] == nodes), None)


def _times(r: float, peer: str) -> str:
    """A ratio peer / ffplanner in words."""
    return f"ffplanner {r:.2f}× faster" if r >= 1 else f"{peer} {1 / r:.2f}× faster"


def targets(rep: dict[str, Any]) -> str:
    """The project's performance targets and what this report measured for them."""
    rows = ["| performance target | measured | met |", "|---|---|:---:|"]

    def add(name: str, value: str, ok: bool | None) -> None:
        rows.append(f"| {name} | {value} | {'–' if ok is None else 'yes' if ok else '**no**'} |")

    def against_acados(name: str, ratios: dict[str, Any], factor: float) -> None:
        """The solver-call target against acados, with the other two ratios reported."""
        ac = ratios["acados"]
        add(
            f"{name} ≥ {factor:g}",
            f"{ac['solve']:.2f}× (repeated solve {ac['total']:.2f}×, from scratch {ac['scratch']:.1f}×)",
            ac["solve"] >= factor,
        )

    g = _at(rep, 100)
    if g:
        runs, ra = _runs(g), g["ratios"]
        ff = runs["ffplanner"]
        add("N = 100: ≤ 6 SQP iterations", f"{ff['iterations']}", ff["iterations"] <= 6)
        add("N = 100: median solve ≤ 40 ms", f"{ff['solve_s'] * 1e3:.1f} ms", ff["solve_s"] <= 0.040)
        if "acados" in ra:
            against_acados("N = 100: acados, the best peer: solve / ffplanner", ra, 3)
        if "casadi_sx" in ra:
            sx = ra["casadi_sx"]
            add("N = 100: solve ≥ 2× faster than CasADi + IPOPT", f"{sx['solve']:.2f}×", sx["solve"] >= 2)
            add(
                "N = 100: time to solution ≥ 5× faster than CasADi + IPOPT (setup-dominated)",
                f"{sx['scratch']:.1f}×",
                sx["scratch"] >= 5,
            )
        js = [r["objective"] for r in g["runs"]]
        spread = (max(js) - min(js)) / ff["objective"]
        add(f"N = 100: J of all {len(js)} within 0.5 %", f"spread {spread:.1e} (relative)", spread <= 5e-3)
    g = _at(rep, 1600)
    if g and "acados" in g["ratios"]:
        against_acados("N = 1600: acados solve / ffplanner", g["ratios"], 5)
    if g and "casadi_sx" in g["ratios"]:
        sx = g["ratios"]["casadi_sx"]
        add(
            "N = 1600: time to solution ≥ 20× below CasADi + IPOPT (setup-dominated)",
            f"{sx['scratch']:.1f}×",
            sx["scratch"] >= 20,
        )
    hz = rep.get("horizon")
    if hz:
        e = hz["exponent_per_iteration"]
        add(
            f"time per iteration ∝ N^p over N = {hz['fit_from']} … {hz['rows'][-1]['nodes']}, p ≤ 1.1",
            f"p = {e:.3f}",
            e <= 1.1,
        )
        add("memory linear in N", f"p = {hz['exponent_memory']:.3f}", abs(hz["exponent_memory"] - 1) <= 0.15)
    dof = rep.get("dof")
    if dof:
        last = dof["rows"][-1]
        add(
            f"flexible link n = {last['segments']} solves",
            "converged" if last["converged"] else "not converged",
            last["converged"],
        )
        target = dof.get("exponent_per_iteration_target", float("nan"))
        if target == target:  # not nan: the target's range was measured
            n0 = dof["target_from_segments"]
            add(
                f"time per iteration ∝ DOF^p over the flexible link n = {n0} … {last['segments']}, p ≤ 1.5",
                f"p = {target:.2f} (over DOF {dof['rows'][0]['dof']} … {last['dof']}: "
                f"{dof['exponent_per_iteration']:.2f})",
                target <= 1.5,
            )
    return "\n".join(rows)


def _qp_share(grp: dict[str, Any]) -> str:
    r = _runs(grp)["acados"]
    last = (r.get("samples_solve_s") or [r["solve_s"]])[-1]  # the extras are the last repeat's
    return f"{100 * r['extra'].get('acados_time_qp_s', 0.0) / last:.0f} %"


def reading(rep: dict[str, Any]) -> str:
    """The comments under the peers' table, with this report's numbers."""
    groups = rep.get("peers", [])
    if not groups:
        return ""
    Ns = ", ".join(str(g["nodes"]) for g in groups)

    def each(solver: str, fmt: Any) -> str:
        return ", ".join(fmt(g) for g in groups if solver in _runs(g))

    lines = ["### Reading the table", ""]
    if all("acados" in _runs(g) for g in groups):
        lines.append(
            "- **acados**, the field's reference and the strongest peer, solves exactly ffplanner's "
            "discretization from ffplanner's cold rigid guess: J agrees to "
            + each("acados", lambda g: f"{g['ratios']['acados']['objective_rel_diff']:.0e}")
            + f" (relative) at N = {Ns}, in "
            + each("acados", lambda g: str(_runs(g)["acados"]["iterations"]))
            + " SQP iterations (ffplanner: "
            + each("ffplanner", lambda g: str(_runs(g)["ffplanner"]["iterations"]))
            + "). **Solver call alone**: "
            + each("acados", lambda g: f"N = {g['nodes']} {_times(g['ratios']['acados']['solve'], 'acados')}")
            + ". **Repeated solve** (acados re-sets its guess, ffplanner transcribes anew and "
            "computes its guess every time): "
            + each("acados", lambda g: f"N = {g['nodes']} {_times(g['ratios']['acados']['total'], 'acados')}")
            + ". **From scratch** acados first generates and compiles C code ("
            + each("acados", lambda g: f"{_runs(g)['acados']['extra'].get('codegen_s', 0):.1f} s")
            + " of its build): "
            + each("acados", lambda g: f"{g['ratios']['acados']['scratch']:.0f}×")
            + " ffplanner's time, setup-dominated ratios that say what one plan costs a user, "
            "not how fast either solver is."
        )
    if all("acados_time_qp_s" in _runs(g).get("acados", {}).get("extra", {}) for g in groups):
        lines.append(
            "- acados spends "
            + each("acados", _qp_share)
            + " of its solve in HPIPM ("
            + each("acados", lambda g: str(_runs(g)["acados"]["extra"].get("qp_iterations", "?")))
            + " interior-point iterations in all): 19 states and 7 controls per stage with 7 "
            "nonlinear equalities, where ffplanner's null-space QP works in the 8 directions "
            "the constraints leave free."
        )
    if all("ffplanner" in _runs(g) and "plan_wall_s" in _runs(g)["ffplanner"]["extra"] for g in groups):
        lines.append(
            "- ffplanner's `plan` also estimates every plan's output error (the true dynamics "
            "driven by the planned u, propagated along the plan's linearization), which no peer "
            "does: the whole call took "
            + each("ffplanner", lambda g: f"{_runs(g)['ffplanner']['extra']['plan_wall_s'] * 1e3:.0f} ms")
            + f" (last repeat) at N = {Ns}, not counted in the table."
        )
    if all("casadi_sx" in _runs(g) for g in groups):
        lines.append(
            "- **CasADi SX by hand + IPOPT** (exact Hessian): its solver call is "
            + each("casadi_sx", lambda g: f"{g['ratios']['casadi_sx']['solve']:.2f}×")
            + f" ffplanner's at N = {Ns}, in "
            + each("casadi_sx", lambda g: str(_runs(g)["casadi_sx"]["iterations"]))
            + " iterations; building the SX graph and `nlpsol` takes "
            + each("casadi_sx", lambda g: f"{_runs(g)['casadi_sx']['build_s']:.2g} s")
            + " once per N, so its from-scratch ratios ("
            + each("casadi_sx", lambda g: f"{g['ratios']['casadi_sx']['scratch']:.0f}×")
            + ") are setup-dominated too."
        )
    if all("ipopt_ffnlp" in _runs(g) for g in groups):
        lines.append(
            "- **ffplanner's NLP + IPOPT** shows what the SQP buys on the very same NLP and "
            "derivatives (Gauss–Newton Hessian): "
            + each("ipopt_ffnlp", lambda g: str(_runs(g)["ipopt_ffnlp"]["iterations"]))
            + f" iterations at N = {Ns}, solver call "
            + each("ipopt_ffnlp", lambda g: f"{g['ratios']['ipopt_ffnlp']['solve']:.1f}×")
            + " ffplanner's."
        )
    for name, why in rep.get("skipped", {}).items():
        lines.append(f"- {NAMES.get(name, name)} did not run: {why}")
    return "\n".join(lines) + "\n"


def _repeats(rep: dict[str, Any]) -> str:
    cfg = rep["config"]
    pairs = zip(cfg["peer_nodes"], cfg["peer_repeats"], strict=True)
    return ", ".join(f"{r} at N = {n}" for n, r in pairs)


def page(rep: dict[str, Any]) -> str:
    """docs/performance.md for ``rep``."""
    m = rep.get("machine", {})
    load = m.get("load_average")
    parts = [
        HEAD.read_text().rstrip(),
        "",
        f"## Results ({rep.get('started', '?')}, wall time {rep.get('wall_time_s', 0):.0f} s)",
        "",
        f"Machine: {m.get('cpus', '?')} cores shared with other jobs (other agents' tests and builds)"
        + (f", load average {load[0]:.1f} at the start" if load else "")
        + (f" and {m['load_average_end'][0]:.1f} at the end" if load and "load_average_end" in m else "")
        + ": a load above the core count slows every solver alike, but makes single figures up "
        "to 2–3× those of a quiet machine"
        + "; versions: "
        + ", ".join(f"{k} {v}" for k, v in rep.get("versions", {}).items())
        + ".",
        "",
        "### Targets",
        "",
        targets(rep),
        "",
    ]
    if rep.get("peers"):
        parts += [
            "### The serial task: ffplanner and the peers side by side",
            "",
            f"Medians of {_repeats(rep)} interleaved repeats; the best peer first after ffplanner.",
            "",
            peers_table(rep["peers"]),
            reading(rep),
        ]
    if "horizon" in rep:
        parts += [
            "### Scaling in the horizon (serial task, same T, ffplanner)",
            "",
            horizon_table(rep["horizon"]),
        ]
    if "dof" in rep:
        parts += [
            f"### Scaling in the degrees of freedom (flexible link, N = {rep['dof']['nodes']})",
            "",
            dof_table(rep["dof"]),
        ]
    if rep.get("robots"):
        parts += [
            "### The real-robot cases, default settings (ffplanner)",
            "",
            "Each task planned as a user would (the grid refined until the estimated output "
            "error meets the tolerance, docs/accuracy.md), then its final grid solved again "
            f"from the cold rigid guess ({rep['config'].get('robot_repeats', '?')} repeats, "
            "median): the first times are what a user waits for, the last ones the SQP alone "
            "on the refined non-uniform grid.",
            "",
            robots_table(rep["robots"]),
        ]
    parts += [TAIL.read_text().rstrip(), ""]
    return "\n".join(parts)


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) not in (1, 2):
        raise SystemExit(__doc__)
    rep = json.loads(Path(argv[0]).read_text())
    out = Path(argv[1]) if len(argv) == 2 else ROOT / "docs" / "performance.md"
    _write(out, page(rep))
    print(f"wrote {out}")
    readme = ROOT / "README.md"
    if len(argv) == 1 and readme.is_file():  # the default target: also the README
        body = readme.read_text()
        start, end = MARKERS
        if start in body and end in body:
            head, rest = body.split(start, 1)
            _, tail = rest.split(end, 1)
            _write(
                readme, f"{head}{start}\n{targets(rep)}\n\n(run of {rep.get('started', '?')})\n{end}{tail}"
            )
            print(f"wrote the targets table into {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
