"""The import structure of ``app/``: no cycle, routers independent, services below routers.

Every ``import app...`` / ``from app... import`` statement counts, at module level or inside a
function (a deferred import is still a dependency). ``app.routers`` (the package's list of
routers) may import the routers; no router may import another, and nothing in
``app.services`` may import a router.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "app"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that the file at ``path`` imports."""
    found: set[str] = set()
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # ``from app.routers import beam`` imports app.routers.beam
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(name for name in names if name in modules)
    return found


def import_graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in APP.rglob("*.py")}
    modules = set(files)
    return {name: imports_of(path, modules) - {name} for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules (first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1 = on the current path, 2 = done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return None


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    """Router-to-router and service-to-router imports, as 'a -> b' strings."""
    bad = []
    for name, targets in sorted(graph.items()):
        for target in sorted(targets):
            to_router = target.startswith("app.routers.")
            if to_router and name.startswith("app.routers."):
                bad.append(f"{name} -> {target} (a router imports another router)")
            if (to_router or target == "app.routers") and name.startswith("app.services"):
                bad.append(f"{name} -> {target} (the service layer imports a router)")
    return bad


def test_the_graph_sees_the_app():
    graph = import_graph()
    assert "app.services.jobs" in graph and "app.routers.simulate" in graph
    assert "app.deps" in graph["app.routers.simulate"]
    assert "app.services.beam" in graph["app.cli.forward"]  # a deferred import inside a function


def test_no_import_cycle_in_app():
    assert find_cycle(import_graph()) is None


def test_no_router_imports_a_router_and_services_import_none():
    assert layer_violations(import_graph()) == []


def test_the_checks_catch_what_they_are_for():
    graph = {"app.a": {"app.b"}, "app.b": {"app.c"}, "app.c": {"app.a"}, "app.d": set()}
    assert find_cycle(graph) == ["app.a", "app.b", "app.c", "app.a"]
    graph = {
        "app.routers.plot": {"app.routers.simulate"},
        "app.routers.simulate": set(),
        "app.services.plot": {"app.routers.plot"},
    }
    assert len(layer_violations(graph)) == 2
