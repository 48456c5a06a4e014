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

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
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


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path, known: set[str], name: str | None = None) -> set[str]:
    """The modules of ``known`` that ``path`` (module ``name``) imports anywhere in it."""
    name = module_name(path) if name is None else name
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for n in names:
            while n and n not in known:  # solver.forward.rollout.run -> solver.forward.rollout
                n = n.rpartition(".")[0]
            if n:
                found.add(n)
    return found


def import_graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in SOLVER.rglob("*.py")}
    known = set(files)
    return {m: imported_modules(p, known) - {m} for m, p in files.items()}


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


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle (first module repeated at the end), or None."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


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
