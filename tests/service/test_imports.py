"""The import structure of ``app/``: no cycle, routers independent, services below routers.

Every ``import app...`` / ``from app... import`` statement counts, at module level or inside a
function (a deferred import is still a dependency). ``app.routers`` (the package's list of
routers) may import the routers; no router may import another, and nothing in
``app.services`` may import a router.
"""

from __future__ import annotations

from tests.imports import ROOT, find_cycle
from tests.imports import import_graph as package_graph

APP = ROOT / "app"


def import_graph() -> dict[str, set[str]]:
    return package_graph(APP)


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
    assert "app.deps" in graph["app.routers.jobs"]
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
