"""Bends are a choice of angles or moment pairs: errors name only the real fault, and a
member left out is taken as 0 and said so in the answer."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings


@pytest.fixture(scope="module")
def bare():
    """The app without its solver pool: every request here is refused before solver work."""
    return TestClient(create_app(Settings()), raise_server_exceptions=False)


def _details(response) -> list[tuple[str, str]]:
    return [(d["field"], d["rule"]) for d in response.json()["details"]]


def test_out_of_range_angles_are_reported_once_each(bare):
    r = bare.post("/v1/simulate", json={"bends": {"tip_back_deg": 90, "toe_in_deg": 90}})
    assert r.status_code == 422
    assert _details(r) == [
        ("bends.tip_back_deg", "less_than_equal"),
        ("bends.toe_in_deg", "less_than_equal"),
    ]
    assert "Extra inputs" not in r.json()["message"]


def test_out_of_range_moment_is_reported_against_the_moment(bare):
    r = bare.post("/v1/simulate", json={"bends": {"m1_Nmm": 3000}})
    assert r.status_code == 422
    assert _details(r) == [("bends.m1_Nmm", "less_than_equal")]


def test_a_misspelt_bend_is_the_only_field_blamed(bare):
    r = bare.post("/v1/simulate", json={"bends": {"tip_bak_deg": 5, "toe_in_deg": 3}})
    assert r.status_code == 422
    assert _details(r) == [("bends.tip_bak_deg", "extra_forbidden")]


@pytest.mark.parametrize("route", ["/v1/simulate", "/v1/simulate/plot"])
def test_angles_and_moments_together_is_one_error(bare, route):
    body = {"bends": {"tip_back_deg": 5, "toe_in_deg": 3, "m1_Nmm": 100, "m2_Nmm": 50}}
    r = bare.post(route, json=body)
    assert r.status_code == 422
    assert _details(r) == [("bends", "angles_or_moments")]
    assert "give angles or moments, not both" in r.json()["message"]


def test_bends_schema_is_a_choice_told_by_kind(bare):
    spec = bare.app.openapi()
    schemas = spec["components"]["schemas"]
    bends = schemas["SimulateRequest"]["properties"]["bends"]
    refs = [item["$ref"].rsplit("/", 1)[1] for item in bends["oneOf"]]
    assert refs == ["BendAngles", "BendMoments"]
    assert bends["discriminator"] == {
        "propertyName": "kind",
        "mapping": {
            "angles": "#/components/schemas/BendAngles",
            "moments": "#/components/schemas/BendMoments",
        },
    }
    for name, kind in (("BendAngles", "angles"), ("BendMoments", "moments")):
        assert "kind" in schemas[name]["required"]
        assert schemas[name]["properties"]["kind"]["const"] == kind
    assert "not both" in bends["description"] and "taken as 0" in bends["description"]


@pytest.mark.parametrize(
    "bends,error",
    [
        ({"kind": "angles", "m1_Nmm": 100}, ("bends.m1_Nmm", "extra_forbidden")),
        ({"kind": "moments", "tip_back_deg": 5}, ("bends.tip_back_deg", "extra_forbidden")),
        ({"kind": "moments", "m1_Nmm": 3000}, ("bends.m1_Nmm", "less_than_equal")),
    ],
)
def test_kind_picks_the_form_and_its_rules(bare, bends, error):
    r = bare.post("/v1/simulate", json={"bends": bends})
    assert r.status_code == 422
    assert _details(r) == [error]


@pytest.mark.parametrize(
    "given,missing",
    [
        ({"tip_back_deg": 5.0}, ["toe_in_deg"]),
        ({"toe_in_deg": 4.0}, ["tip_back_deg"]),
        ({"m1_Nmm": 150.0}, ["m2_Nmm"]),
        ({}, ["tip_back_deg", "toe_in_deg"]),
    ],
)
def test_a_bend_left_out_is_taken_as_zero_and_said_so(client, given, missing):
    names = ("m1_Nmm", "m2_Nmm") if "m1_Nmm" in given else ("tip_back_deg", "toe_in_deg")
    full = {**dict.fromkeys(names, 0.0), **given}
    one = client.post("/v1/simulate", json={"bends": given, "history_every": 1500})
    both = client.post("/v1/simulate", json={"bends": full, "history_every": 1500})
    assert one.status_code == 200 and both.status_code == 200, (one.text, both.text)
    one, both = one.json(), both.json()
    assert one["bends"]["taken_as_zero"] == missing
    assert any(all(name in w for name in missing) and "taken as 0" in w for w in one["warnings"]), (
        one["warnings"]
    )
    assert both["bends"]["taken_as_zero"] == [] and both["warnings"] == []
    assert one["final"] == both["final"]  # the members left out really were 0
