"""Every answer a clinician might act on carries the one caveat list, with the same name and
shape: walked from the published OpenAPI, so a route added without it fails here."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = json.loads((ROOT / "openapi.json").read_text())
SCHEMAS = SPEC["components"]["schemas"]

NOT_ANSWERS = {
    "/v1/cases/default": "the default case itself, no computation",
    "/v1/cases/fe-fitted": "a named case, no computation",
    "/v1/plans/{plan_id}/rerun": "a comparison of two answers, each with its own caveats",
}
"""JSON routes under /v1 whose answer is not itself something to act on."""

OTHER_SHAPE: dict[str, str] = {}
"""Answers whose ``caveats`` do not have the shared shape yet (docs/API.md says so)."""

RECORD_ANSWER = {"response", "result"}
"""A plan's or job's field that holds the stored answer."""


def _name(ref: str) -> str:
    return ref.rsplit("/", 1)[-1]


def _refs(schema: dict) -> list[str]:
    """The component names a schema is (a $ref, or the variants of a union)."""
    if "$ref" in schema:
        return [_name(schema["$ref"])]
    return [n for v in schema.get("oneOf", []) + schema.get("anyOf", []) for n in _refs(v)]


def _answer_schemas() -> list[tuple[str, str]]:
    """(route, component) of every JSON 2xx answer under /v1, stored answers of plans and
    jobs included; pages of lists are their items' summaries and are left out."""
    out = []
    for route, item in SPEC["paths"].items():
        if not route.startswith("/v1/") or route in NOT_ANSWERS:
            continue
        for op in item.values():
            for status, response in op["responses"].items():
                media = response.get("content", {}).get("application/json")
                if not status.startswith("2") or media is None:
                    continue
                for name in _refs(media["schema"]):
                    props = SCHEMAS[name].get("properties", {})
                    if "items" in props and "next_cursor" in props:
                        continue  # a page: summaries without answers
                    held = RECORD_ANSWER & set(props)
                    if held:  # a plan or job: its stored answer, per kind
                        for field in held:
                            out += [(f"{route} {name}.{field}", n) for n in _refs(props[field])]
                    else:
                        out.append((route, name))
    return sorted(set(out))


ANSWERS = _answer_schemas()


def test_the_walk_finds_every_kind_of_answer():
    found = {name for _, name in ANSWERS}
    expected = {
        "BeamResponse",
        "LoopResponse",
        "SimulateResponse",
        "OptimiseResponse",
        "CalibrateResponse",
        "MapResponse",
        "SweepResponse",
        "AnatomyRecord",
        *OTHER_SHAPE,
    }
    assert found == expected, found ^ expected
    assert any("PlanRecord.response" in where for where, _ in ANSWERS)
    assert any("JobRecord.result" in where for where, _ in ANSWERS)


@pytest.mark.parametrize("where,name", ANSWERS)
def test_every_answer_has_the_caveat_list(where, name):
    schema = SCHEMAS[name]
    assert "caveats" in schema["properties"], (where, name)
    if name in OTHER_SHAPE:
        pytest.xfail(OTHER_SHAPE[name])
    assert "caveats" in schema.get("required", []), (where, name)
    caveats = schema["properties"]["caveats"]
    assert caveats["type"] == "array" and _refs(caveats["items"]) == ["Caveat"], (where, name)
    for old in ("warnings", "assumptions"):
        if old in schema["properties"]:
            assert schema["properties"][old].get("deprecated") is True, (where, name, old)


def test_the_caveat_is_code_message_field():
    caveat = SCHEMAS["Caveat"]
    assert set(caveat["required"]) == {"code", "message", "field"}
    assert caveat["properties"]["code"]["type"] == "string"
    assert caveat["properties"]["message"]["type"] == "string"
    assert {t.get("type") for t in caveat["properties"]["field"]["anyOf"]} == {"string", "null"}
