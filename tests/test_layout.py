"""The project's layout: no import circle among its modules, counting imports inside functions.

A lazy import inside a function breaks a circle at run time but not in the
design: the two modules still need each other, so the one that should sit
below cannot be read, tested or reused without the other.  The graph is built
from the source with :mod:`ast`, so nothing is imported to check it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("comparisons", "lagrangian", "pvfem")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_imports(path: Path, modules: set[str]) -> set[str]:
    """The project modules ``path`` imports anywhere in its body (``from a import b`` counts ``a.b``
    when that is a module, else ``a``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in modules else node.module
                     for alias in node.names]
        else:
            continue
        found.update(name for name in names if name in modules)
    return found


def import_graph() -> dict[str, set[str]]:
    files = [p for package in PACKAGES for p in (ROOT / package).rglob("*.py")]
    modules = {module_name(p) for p in files}
    return {module_name(p): project_imports(p, modules) - {module_name(p)} for p in files}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as ``[a, b, ..., a]``, or ``None``."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_circle_through_a_lazy_import():
    # The shape of the circle this test was written against (report -> studies -> speed -> report).
    graph = {"report": {"studies"}, "studies": {"speed"}, "speed": {"report"}, "cli": {"report"}}
    assert find_cycle(graph) == ["report", "studies", "speed", "report"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_graph_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("def f():\n    from comparisons.studies import channel\n    import lagrangian.cell\n")
    assert project_imports(source, {"comparisons.studies", "comparisons.studies.channel", "lagrangian.cell"}) == {
        "comparisons.studies.channel", "lagrangian.cell"}


def test_no_import_circle_among_the_project_modules():
    graph = import_graph()
    assert "comparisons.report" in graph and "lagrangian.adaptive" in graph
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))
