"""The registry of kinds: every entry resolves, and the tables that read it agree with it."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import get_args

import pytest
from pydantic import BaseModel

from app import limits, registry
from app.errors import ServiceError
from app.registry import REGISTRY
from app.settings import Settings

ENTRIES = [pytest.param(k, id=k.name) for k in REGISTRY]


@pytest.mark.parametrize("kind", ENTRIES)
def test_every_reference_of_an_entry_resolves(kind):
    assert issubclass(kind.request_model(), BaseModel)
    response = kind.response_model()
    assert response is None or issubclass(response, BaseModel)
    assert callable(kind.job_function())
    assert kind.limits is None or callable(kind.limits_check())
    examples = kind.openapi_examples()
    assert examples and all({"summary", "value"} <= set(e) for e in examples.values())


@pytest.mark.parametrize("kind", ENTRIES)
def test_every_example_is_a_body_within_the_limits(kind):
    """The docs' examples of a kind validate as its request and pass its limits."""
    for name, example in kind.openapi_examples().items():
        body = kind.request_model().model_validate(example["value"])
        limits.check_body(kind.name, body, Settings())  # raises if it breaks a limit
        assert body.model_dump(mode="json"), name


def test_names_are_unique_and_the_tables_read_the_registry():
    from app.schemas import PLAN_KINDS, PlanKind
    from app.services import kinds
    from app.services.jobs import JOBS

    names = [k.name for k in REGISTRY]
    assert len(names) == len(set(names))
    assert JOBS == {k.name: k.job_function() for k in REGISTRY}
    assert PLAN_KINDS == get_args(PlanKind) == kinds.KINDS == registry.PLAN_KINDS
    assert kinds.KINDS == ("optimise", "simulate", "calibrate", "map", "sweep")
    assert set(JOBS) == {*kinds.KINDS, "beam", "loop", "plot", "map_plot", "anatomy"}


def test_a_kinds_own_limit_comes_from_its_entry():
    """'map' checks its grid (its entry names the check); 'simulate' has none of its own."""
    from app.schemas.map import MapRequest
    from app.schemas.simulate import SimulateRequest

    big = MapRequest.model_validate(
        {
            "grid": {
                "tip_back_deg": {"start": 0, "stop": 45, "step": 0.1},
                "toe_in_deg": {"start": 0, "stop": 45, "step": 0.1},
            }
        }
    )
    settings = Settings()
    with pytest.raises(ServiceError) as info:
        limits.check_body("map", big, settings)
    assert info.value.code == "limit_exceeded" and info.value.details[0]["field"] == "grid"
    assert registry.BY_NAME["simulate"].limits is None
    limits.check_body("simulate", SimulateRequest.model_validate({}), settings)


def test_the_registry_imports_nothing_of_the_app():
    """Every layer may read it: its references are names, imported on first use."""
    tree = ast.parse(Path(registry.__file__).read_text())
    modules = {
        alias.name if isinstance(node, ast.Import) else node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    }
    assert modules and not [m for m in modules if m.split(".")[0] in ("app", "solver")]


def test_load_names_the_missing_part():
    assert registry.load("app.limits:check_body") is limits.check_body
    with pytest.raises(AttributeError):
        registry.load("app.limits:no_such_check")
    with pytest.raises(ModuleNotFoundError):
        registry.load("app.no_such_module:x")
