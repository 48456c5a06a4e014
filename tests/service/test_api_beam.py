"""POST /v1/beam, GET /v1/cases/default, GET /healthz and their 422s."""

from __future__ import annotations

import pytest


def test_paper_curl_example(client):
    """docs/API.md's curl example; the digits are regression pins of the model's output as
    the docs print them (the paper's own values: tests/model/test_paper_validation.py)."""
    r = client.post("/v1/beam", json={"case": {"brackets": {"interbracket_distance_mm": 11.5}}})
    assert r.status_code == 200
    body = r.json()
    assert round(body["net_force_ratio"], 3) == 0.514
    assert round(body["tip_deg"], 2) == 8.90
    assert round(body["rotation_deg"], 2) == 3.50
    assert body["suggested_bends"]["tip_back_deg"] == pytest.approx(body["tip_with_play_deg"])
    assert body["net_force_N"] == pytest.approx(2.0 * body["net_force_ratio"])


def test_empty_case_is_the_paper_case(client):
    a = client.post("/v1/beam", json={}).json()
    b = client.post("/v1/beam", json={"case": client.get("/v1/cases/default").json()}).json()
    assert a == b


def test_default_case_round_trips(client):
    case = client.get("/v1/cases/default").json()
    assert case["wire"]["height_in"] == 0.018
    assert case["brackets"]["interbracket_distance_mm"] == 16.1
    assert case["steps"] == 1500


def test_healthz(client):
    assert client.get("/healthz").json()["status"] == "ok"


BAD = [  # (label, the field the body sets, its value, the rule it breaks)
    ("wire larger than slot", "case.wire.height_in", 0.024, "wire_fits_slot"),
    ("wire wider than slot depth", "case.wire.width_in", 0.029, "wire_fits_slot"),
    ("negative force", "case.mechanics.protraction_force_N", -1.0, "greater_than"),
    ("loop beyond the clamp", "case.loop.distance_from_molar_bracket_mm", 17.0, "loop_inside_span"),
    (
        "loop on the bracket",
        "case.loop.distance_from_molar_bracket_mm",
        2.0,
        "loop_clear_of_molar_bracket",
    ),
    ("unknown field", "case.wire.hieght_in", 0.018, "extra_forbidden"),
    ("unknown top-level field", "cse", {}, "extra_forbidden"),
    ("string for a number", "case.mechanics.friction_coefficient", "0.15", "float_type"),
    ("friction above 1", "case.mechanics.friction_coefficient", 1.5, "less_than_equal"),
    ("zero width bracket", "case.brackets.molar_bracket_width_mm", 0, "greater_than"),
]


def _body_setting(field: str, value: object) -> dict:
    """The body that sets only the dotted ``field`` to ``value``."""
    for key in reversed(field.split(".")):
        value = {key: value}
    return value


@pytest.mark.parametrize("label,field,value,rule", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_field_and_rule(client, label, field, value, rule):
    r = client.post("/v1/beam", json=_body_setting(field, value))
    assert r.status_code == 422, label
    payload = r.json()
    assert payload["error"] == "validation_error"
    assert any(d["field"] == field and d["rule"] == rule for d in payload["details"]), payload
    assert field in payload["message"]


def test_nan_is_rejected(client):
    text = '{"case": {"mechanics": {"protraction_force_N": NaN}}}'
    r = client.post("/v1/beam", content=text, headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert r.json()["details"][0]["field"] == "case.mechanics.protraction_force_N"


def test_malformed_json_is_400(client):
    r = client.post("/v1/beam", content="{bad", headers={"content-type": "application/json"})
    assert r.status_code == 400
    assert r.json()["error"] == "malformed_json"


def test_missing_body_is_422(client):
    r = client.post("/v1/beam")
    assert r.status_code == 422
    assert r.json()["details"][0]["rule"] == "missing"
