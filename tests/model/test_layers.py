"""The solver's layers: every import (module level, deferred inside a function, or under
``TYPE_CHECKING``) runs down the layer order, and no modules import each other in a circle.

Order (lower never imports higher; same-row packages never import each other):

    engine, model          independent of each other
    forward                engine, model
    solves, studies        forward and below, not each other
    validation             everything above this row
    figures                everything but itself above
    api                    the one module app/ may import (tests/service/test_imports.py)
"""

from __future__ import annotations

import pytest

from tests.imports import ROOT, find_cycle, imported_modules
from tests.imports import import_graph as package_graph

SOLVER = ROOT / "solver"

BASE = {"engine": set(), "model": set()}
ALLOWED: dict[str, set[str]] = {
    **BASE,
    "forward": {"engine", "model"},
    "solves": {"engine", "model", "forward"},
    "studies": {"engine", "model", "forward"},
    "validation": {"engine", "model", "forward", "solves", "studies"},
    "figures": {"engine", "model", "forward", "solves", "studies", "validation"},
    "api": {"engine", "model", "forward", "solves", "studies", "validation", "figures"},
}
"""Per layer, the other layers it may import (itself always)."""


def import_graph() -> dict[str, set[str]]:
    return package_graph(SOLVER)


def layer(module: str) -> str | None:
    """``solver.forward.rollout`` -> ``forward``; ``solver.api`` -> ``api``; None for the
    package itself (``solver``), which imports nothing."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    """``a -> b`` for every import against the layer order."""
    out = []
    for source, targets in sorted(graph.items()):
        here = layer(source)
        for target in sorted(targets):
            there = layer(target)
            if there is None:
                continue  # the ``solver`` package's docstring module
            if here is None or (there != here and there not in ALLOWED[here]):
                out.append(f"{source} ({here}) -> {target} ({there})")
    return out


def test_every_solver_module_is_in_a_layer():
    graph = import_graph()
    unknown = sorted(m for m in graph if layer(m) not in (None, *ALLOWED))
    assert not unknown, f"modules outside the layer packages: {unknown}"
    assert all(layer(m) in ALLOWED for m in graph if m.count(".") >= 2)


def test_imports_run_down_the_layer_order():
    assert layer_violations(import_graph()) == []


def test_no_import_circle_in_the_solver():
    assert find_cycle(import_graph()) is None


def test_the_checks_catch_a_violation_and_a_circle():
    """The checker itself: an import up the order, a same-row import and a circle."""
    graph = {
        "solver.model.case": {"solver.forward.rollout"},
        "solver.solves.inverse": {"solver.studies.grid"},
        "solver.forward.rollout": {"solver.forward.batch"},
        "solver.forward.batch": {"solver.forward.rollout"},
    }
    assert layer_violations(graph) == [
        "solver.model.case (model) -> solver.forward.rollout (forward)",
        "solver.solves.inverse (solves) -> solver.studies.grid (studies)",
    ]
    assert find_cycle(graph) == [
        "solver.forward.batch",
        "solver.forward.rollout",
        "solver.forward.batch",
    ]


@pytest.mark.parametrize(
    "text",
    [
        "from solver.forward import rollout\n",
        "def f():\n    from solver.forward.rollout import run\n",
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import solver.forward.rollout\n",
    ],
    ids=["module-level", "deferred", "type-checking"],
)
def test_every_kind_of_import_is_seen(tmp_path, text):
    known = {"solver.forward.rollout", "solver.model.case"}
    probe = tmp_path / "case.py"
    probe.write_text(text)
    assert imported_modules(probe, known, "solver.model.case") == {"solver.forward.rollout"}
