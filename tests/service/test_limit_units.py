"""A limit message says the limit with its unit (units live in the field names)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.errors import unit_of
from app.main import create_app
from app.settings import Settings


@pytest.fixture(scope="module")
def bare():
    return TestClient(create_app(Settings()), raise_server_exceptions=False)


@pytest.mark.parametrize(
    "route,body,field,says",
    [
        (
            "/v1/simulate",
            {"case": {"mechanics": {"protraction_force_N": 20}}},
            "case.mechanics.protraction_force_N",
            "less than or equal to 10 N",
        ),
        ("/v1/simulate", {"bends": {"tip_back_deg": 90}}, "bends.tip_back_deg", "45 deg"),
        (
            "/v1/simulate",
            {"bends": {"kind": "moments", "m1_Nmm": 3000}},
            "bends.m1_Nmm",
            "2000 N mm",
        ),
        (
            "/v1/map",
            {"grid": {"kind": "angles", "tip_back_deg": {"stop": 60}}},
            "grid.tip_back_deg.stop",
            "45 deg",
        ),
        ("/v1/loop", {"bracket_position_mm": 50}, "bracket_position_mm", "40 mm"),
        ("/v1/simulate", {"history_every": 0}, "history_every", "1 steps"),
    ],
)
def test_bound_messages_carry_the_unit(bare, route, body, field, says):
    r = bare.post(route, json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["details"][0]
    assert detail["field"] == field
    assert detail["message"].endswith(says), detail
    assert r.json()["message"].endswith(says)


def test_a_plain_number_gets_no_unit():
    assert unit_of(["case", "mechanics", "friction_coefficient"]) is None
    assert unit_of(["grid", "m1_Nmm", "step"]) == "N mm"
