"""The package's import graph: module-level and function-level imports alike, no cycles."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ffplanner"


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """Module → the package modules it imports anywhere in its body (relative or
    absolute ``from`` imports and ``import ffplanner.x``); the package's ``__init__``,
    which only re-exports, is left out."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            graph[m] |= {t for t in targets if t in mods and t != m}
    graph.pop("ffplanner", None)
    for deps in graph.values():
        deps.discard("ffplanner")
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return found


def test_the_import_graph_has_no_cycles():
    graph = import_graph()
    assert len(graph) > 40 and graph["ffplanner.planner"]  # the graph was read
    assert cycles(graph) == []


def test_the_cycle_check_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _private_imports() -> list[str]:
    """``from ffplanner.x import _name`` anywhere in the package, the tests or the
    scripts: a private name used outside its module."""
    root = PACKAGE.parent
    found = []
    for folder in ("ffplanner", "tests", "scripts", "benchmarks"):
        for p in (root / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and (
                    node.level or (node.module or "").startswith("ffplanner")
                ):
                    found += [
                        f"{p.relative_to(root)}: {a.name}"
                        for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")
                    ]
    return found


def test_no_private_name_is_imported_from_another_module():
    assert _private_imports() == []


#: the most lines one module may have: one job per module
MAX_LINES = 500


def test_no_module_is_over_the_line_limit():
    sizes = {
        str(p.relative_to(PACKAGE.parent)): len(p.read_text(encoding="utf-8").splitlines())
        for p in PACKAGE.rglob("*.py")
    }
    assert len(sizes) > 40
    assert {m: n for m, n in sizes.items() if n > MAX_LINES} == {}


def test_no_nlp_solver_is_called_inside_the_package():
    """The peers the benchmarks compare with (CasADi's nlpsol, IPOPT, acados) live in
    benchmarks/, so the package never needs them."""
    words = ("nlpsol", "import casadi", "from casadi", "acados_template", "acadosocp")
    hits = [
        f"{p.relative_to(PACKAGE.parent)}: {w}"
        for p in PACKAGE.rglob("*.py")
        for w in words
        if w in p.read_text(encoding="utf-8").lower()
    ]
    assert hits == []
