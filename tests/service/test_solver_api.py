"""``app/`` uses the solver only through ``solver.api``, and every public name there resolves.

Every import statement of ``app/`` counts: at module level, inside a function (deferred) or
under ``if TYPE_CHECKING:``. ``from solver.api import X`` and ``from solver import api`` are
allowed; any other module of ``solver`` (``import solver``, ``from solver.model.case import
Case``, ``from solver import studies``) is a violation.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from solver import api

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "app"


def solver_imports(source: str, filename: str = "<source>") -> list[tuple[int, str, list[str]]]:
    """``(line, module, names)`` of every import of ``solver`` or a submodule in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "solver" or alias.name.startswith("solver."):
                    found.append((node.lineno, alias.name, []))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "solver" or node.module.startswith("solver."):
                found.append((node.lineno, node.module, [a.name for a in node.names]))
    return found


def violations(source: str, filename: str = "<source>") -> list[str]:
    """The solver imports of ``source`` that are not ``solver.api``, as 'file:line: what'."""
    bad = []
    for line, module, names in solver_imports(source, filename):
        if module == "solver.api" or (module == "solver" and names == ["api"]):
            continue
        what = f"from {module} import {', '.join(names)}" if names else f"import {module}"
        bad.append(f"{filename}:{line}: {what} (use solver.api)")
    return bad


def app_files() -> list[Path]:
    return sorted(APP.rglob("*.py"))


def test_app_imports_the_solver_only_through_its_api():
    bad = [v for path in app_files() for v in violations(path.read_text(), str(path))]
    assert bad == []


def test_the_check_sees_every_kind_of_import():
    source = (
        "from typing import TYPE_CHECKING\n"
        "import solver\n"
        "from solver.model.case import Case\n"
        "from solver import studies\n"
        "from solver.api import Case as C\n"
        "from solver import api\n"
        "if TYPE_CHECKING:\n"
        "    from solver.solves.inverse import Options\n"
        "def f():\n"
        "    from solver.forward import rollout\n"
        "    import solver.studies.sweep\n"
    )
    assert [v.split(": ", 1)[1] for v in violations(source)] == [
        "import solver (use solver.api)",
        "from solver.model.case import Case (use solver.api)",
        "from solver import studies (use solver.api)",
        "from solver.solves.inverse import Options (use solver.api)",
        "from solver.forward import rollout (use solver.api)",
        "import solver.studies.sweep (use solver.api)",
    ]


def test_the_app_uses_the_solver_somewhere():
    """The walk sees real imports (a walk that found none would pass the first test)."""
    used = [i for path in app_files() for i in solver_imports(path.read_text(), str(path))]
    assert len(used) > 20
    assert any(module == "solver" for _, module, _ in used)  # from solver import api
    assert any(module == "solver.api" for _, module, _ in used)


def test_every_name_the_app_imports_is_public():
    """``from solver.api import X``: X is in ``__all__``; ``api.X``: X is in ``__all__``."""
    used: set[str] = set()
    for path in app_files():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "solver.api":
                used.update(a.name for a in node.names)
            elif (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "api"
            ):
                used.add(node.attr)
    assert used, "the walk found no use of solver.api"
    assert sorted(used - set(api.__all__)) == []


@pytest.mark.parametrize("name", api.__all__)
def test_every_public_name_resolves(name):
    assert getattr(api, name) is not None


def test_names_map_to_the_attribute_of_their_module():
    import importlib

    for name, (module, attribute) in api._NAMES.items():
        assert getattr(api, name) is getattr(importlib.import_module(module), attribute), name
    assert set(api.__all__) == {*api._NAMES, "source_root"}
    assert sorted(dir(api)) == sorted(api.__all__)
    with pytest.raises(AttributeError, match="no attribute 'rollout'"):
        api.rollout  # noqa: B018 - a module, not a public name


def test_the_type_checking_imports_match_the_lazy_table():
    """What type checkers see (the ``if TYPE_CHECKING:`` imports) is what runs (``_NAMES``)."""
    tree = ast.parse(Path(api.__file__).read_text())
    seen: dict[str, tuple[str, str]] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for stmt in node.body:
                assert isinstance(stmt, ast.ImportFrom)
                for alias in stmt.names:
                    seen[alias.asname or alias.name] = (stmt.module, alias.name)
    assert seen == api._NAMES


def test_source_root_is_the_solver_package():
    import solver

    assert api.source_root() == Path(solver.__file__).resolve().parent
