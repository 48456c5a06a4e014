"""Nonsense in, the documented status and a message naming the problem out (docs/API.md: Errors).

The app runs with an API key; every row sends it except the rows about the key. Every
bad request is refused before any solver work, so no worker pool is needed here.
"""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

KEY = "test-key-0123456789"
AUTH = {"Authorization": f"Bearer {KEY}"}
JSON = {"content-type": "application/json"}


@pytest.fixture(scope="module")
def client():
    # no lifespan (no `with`): nothing below may reach a solver worker
    return TestClient(create_app(Settings(api_key=KEY)), raise_server_exceptions=False)


def case(**sections) -> dict:
    return {"case": sections}


# the headers and the expected (status, error, field, rule, message part) shared by rows
STEPS_OVER_LIMIT = (
    {},
    422,
    "limit_exceeded",
    "case.steps",
    "max_steps",
    "above the limit of 20000 steps",
)
MALFORMED = ({}, 400, "malformed_json", "body", "json_invalid", "malformed JSON")


# label, route, body (dict = JSON, str/bytes = raw), extra headers,
# status, error code, field, rule, words the message must contain
ROWS = [
    (
        "wire taller than the slot",
        "/v1/beam",
        case(wire={"height_in": 0.024}),
        {},
        422,
        "validation_error",
        "case.wire.height_in",
        "wire_fits_slot",
        "must fit the slot",
    ),
    (
        "wire wider than the slot",
        "/v1/simulate",
        case(wire={"width_in": 0.029}),
        {},
        422,
        "validation_error",
        "case.wire.width_in",
        "wire_fits_slot",
        "slot_depth_in",
    ),
    (
        "zero bracket width",
        "/v1/beam",
        case(brackets={"molar_bracket_width_mm": 0}),
        {},
        422,
        "validation_error",
        "case.brackets.molar_bracket_width_mm",
        "greater_than",
        "greater than 0.5",
    ),
    (
        "zero wire height",
        "/v1/optimise",
        case(wire={"height_in": 0}),
        {},
        422,
        "validation_error",
        "case.wire.height_in",
        "greater_than",
        "greater than 0.005",
    ),
    (
        "negative loop diameter",
        "/v1/simulate",
        case(loop={"diameter_mm": -1.0}),
        {},
        422,
        "validation_error",
        "case.loop.diameter_mm",
        "greater_than_equal",
        "greater than or equal to 0",
    ),
    (
        "negative force",
        "/v1/optimise",
        case(mechanics={"protraction_force_N": -2.0}),
        {},
        422,
        "validation_error",
        "case.mechanics.protraction_force_N",
        "greater_than",
        "greater than 0",
    ),
    (
        "negative PDL thickness",
        "/v1/simulate",
        case(molar={"pdl": {"thickness_mm": -0.2}}),
        {},
        422,
        "validation_error",
        "case.molar.pdl.thickness_mm",
        "greater_than",
        "greater than",
    ),
    (
        "friction above 1",
        "/v1/beam",
        case(mechanics={"friction_coefficient": 1.5}),
        {},
        422,
        "validation_error",
        "case.mechanics.friction_coefficient",
        "less_than_equal",
        "less than or equal to 1",
    ),
    (
        "loop beyond the premolar clamp",
        "/v1/simulate",
        case(loop={"distance_from_molar_bracket_mm": 17.0}),
        {},
        422,
        "validation_error",
        "case.loop.distance_from_molar_bracket_mm",
        "loop_inside_span",
        "between the molar bracket and the premolar clamp",
    ),
    (
        "loop on the molar bracket",
        "/v1/beam",
        case(loop={"distance_from_molar_bracket_mm": 2.0}),
        {},
        422,
        "validation_error",
        "case.loop.distance_from_molar_bracket_mm",
        "loop_clear_of_molar_bracket",
        "mesial of the molar bracket",
    ),
    (
        "steps above the limit (simulate)",
        "/v1/simulate",
        {"case": {"steps": 20_001}},
        *STEPS_OVER_LIMIT,
    ),
    (
        "steps above the limit (optimise)",
        "/v1/optimise",
        {"case": {"steps": 50_000}},
        *STEPS_OVER_LIMIT,
    ),
    (
        "history over 10000 rows",
        "/v1/simulate",
        {"case": {"steps": 20_000}, "history_every": 1},
        {},
        422,
        "limit_exceeded",
        "history_every",
        "max_history_rows",
        "above the limit of 10000 rows",
    ),
    (
        "zero history stride",
        "/v1/simulate",
        {"history_every": 0},
        {},
        422,
        "validation_error",
        "history_every",
        "greater_than_equal",
        "greater than or equal",
    ),
    (
        "NaN",
        "/v1/beam",
        '{"case": {"mechanics": {"protraction_force_N": NaN}}}',
        {},
        422,
        "validation_error",
        "case.mechanics.protraction_force_N",
        "finite_number",
        "finite number",
    ),
    (
        "Infinity",
        "/v1/simulate",
        '{"case": {"loop": {"diameter_mm": Infinity}}}',
        {},
        422,
        "validation_error",
        "case.loop.diameter_mm",
        "finite_number",
        "finite number",
    ),
    (
        "string for a number",
        "/v1/beam",
        case(mechanics={"friction_coefficient": "0.15"}),
        {},
        422,
        "validation_error",
        "case.mechanics.friction_coefficient",
        "float_type",
        "valid number",
    ),
    (
        "fraction for the step count",
        "/v1/simulate",
        {"case": {"steps": 1500.5}},
        {},
        422,
        "validation_error",
        "case.steps",
        "int_type",
        "valid integer",
    ),
    (
        "list for the case",
        "/v1/optimise",
        {"case": [1, 2]},
        {},
        422,
        "validation_error",
        "case",
        "model_attributes_type",
        "valid dictionary",
    ),
    (
        "unknown nested field",
        "/v1/beam",
        case(wire={"hieght_in": 0.018}),
        {},
        422,
        "validation_error",
        "case.wire.hieght_in",
        "extra_forbidden",
        "not permitted",
    ),
    (
        "unknown top-level field",
        "/v1/simulate",
        {"cse": {}},
        {},
        422,
        "validation_error",
        "cse",
        "extra_forbidden",
        "not permitted",
    ),
    ("empty body", "/v1/beam", "", {}, 422, "validation_error", "body", "missing", "send {}"),
    (
        "malformed JSON",
        "/v1/simulate",
        '{"case": {',
        *MALFORMED,
    ),
    (
        "body not UTF-8",
        "/v1/beam",
        b'{"case": "\xff"}',
        *MALFORMED,
    ),
    (
        "not sent as JSON",
        "/v1/beam",
        "{}",
        {"content-type": "text/plain"},
        415,
        "unsupported_media_type",
        "header.content-type",
        "json_content_type",
        "Content-Type: application/json",
    ),
    (
        "body over 64 KiB",
        "/v1/optimise",
        '{"pad": "' + "x" * 65_536 + '"}',
        {},
        413,
        "payload_too_large",
        "body",
        "max_body_bytes",
        "larger than the limit of 65536 bytes",
    ),
    (
        "missing API key",
        "/v1/beam",
        {},
        {"Authorization": None},
        401,
        "unauthorized",
        "header.authorization",
        "missing",
        "missing API key",
    ),
    (
        "wrong API key",
        "/v1/simulate",
        {},
        {"Authorization": "Bearer wrong-key"},
        401,
        "unauthorized",
        "header.authorization",
        "invalid_api_key",
        "invalid API key",
    ),
    (
        "API key without Bearer",
        "/v1/optimise",
        {},
        {"Authorization": KEY},
        401,
        "unauthorized",
        "header.authorization",
        "bearer_scheme",
        "Bearer <key>",
    ),
]


@pytest.mark.parametrize(
    "label,route,body,headers,status,code,field,rule,words", ROWS, ids=[r[0] for r in ROWS]
)
def test_bad_input_gets_the_documented_answer(
    client, label, route, body, headers, status, code, field, rule, words
):
    sent = {**AUTH, **JSON, **headers}
    sent = {k: v for k, v in sent.items() if v is not None}
    content = json.dumps(body) if isinstance(body, dict) else body
    r = client.post(route, content=content, headers=sent)
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == "application/json"
    payload = r.json()
    assert set(payload) == {"error", "message", "details"}
    assert payload["error"] == code
    assert any(d["field"] == field and d["rule"] == rule for d in payload["details"]), payload
    assert words in payload["message"], payload["message"]
    if status == 422 and code == "validation_error":
        assert field in payload["message"]
    assert "Traceback" not in r.text


def test_the_key_rows_get_a_bearer_challenge(client):
    r = client.post("/v1/beam", json={})
    assert r.status_code == 401
    assert r.headers["www-authenticate"].startswith("Bearer")


def test_with_the_key_a_good_request_succeeds(client):
    r = client.post("/v1/beam", json={}, headers=AUTH)
    assert r.status_code == 200 and r.json()["tip_deg"] > 0


def test_unknown_route_and_wrong_method_answer_json(client):
    r = client.get("/v1/nothing-here", headers=AUTH)
    assert (r.status_code, r.json()["error"]) == (404, "not_found")
    assert "/v1/nothing-here" in r.json()["message"]
    r = client.get("/v1/beam", headers=AUTH)
    assert (r.status_code, r.json()["error"]) == (405, "method_not_allowed")
    assert "POST" in r.headers["allow"]
