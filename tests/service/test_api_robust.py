"""POST /v1/optimise with objective 'robust': verified per-scenario figures and validation."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

TOL = 1e-9
FRICTIONS = (0.10, 0.15, 0.20, 0.25, 0.30)


pytestmark = pytest.mark.usefixtures("ready_client")


def _final(client, case: dict, bends: dict) -> dict:
    r = client.post("/v1/simulate", json={"case": case, "bends": bends, "history_every": 10**6})
    assert r.status_code == 200, r.text
    return r.json()["final"]


def _angles(bends: dict) -> dict:
    return {"tip_back_deg": bends["tip_back_deg"], "toe_in_deg": bends["toe_in_deg"]}


@pytest.fixture(scope="module")
def worst(client) -> dict:
    r = client.post("/v1/optimise", json={"objective": "robust"})
    assert r.status_code == 200, r.text
    return r.json()


def test_the_default_scenarios_are_the_papers_friction_range(worst: dict):
    scenarios = worst["robust"]["scenarios"]
    assert [s["scenario"] for s in scenarios] == [
        {"mechanics": {"friction_coefficient": mu}} for mu in FRICTIONS
    ]
    assert worst["robust"]["measure"] == "worst"


def test_robust_worst_case_is_no_worse_than_the_nominal_answers(worst: dict):
    rob, nom = worst["robust"]["worst_robust"], worst["robust"]["worst_nominal"]
    assert rob["abs_max_deg"] <= nom["abs_max_deg"] + TOL
    # the worst cases are what the per-scenario figures say
    figures = [s["robust"] for s in worst["robust"]["scenarios"]]
    assert rob["abs_tip_deg"] == max(abs(f["tip_deg"]) for f in figures)
    assert rob["abs_rotation_deg"] == max(abs(f["rotation_deg"]) for f in figures)


def test_each_scenario_figure_equals_an_independent_simulate_run(client, worst: dict):
    robust_bends = _angles(worst["bends"])
    nominal_bends = _angles(worst["robust"]["nominal_bends"])
    for mu, s in zip(FRICTIONS, worst["robust"]["scenarios"], strict=True):
        case = {"mechanics": {"friction_coefficient": mu}}
        for key, bends in (("robust", robust_bends), ("nominal", nominal_bends)):
            final = _final(client, case, bends)
            assert abs(s[key]["tip_deg"] - final["tip_deg"]) <= TOL, (mu, key)
            assert abs(s[key]["rotation_deg"] - final["rotation_deg"]) <= TOL, (mu, key)
    # `final` is the request's case (friction 0.15) at the robust bends
    base = _final(client, {}, robust_bends)
    assert all(abs(worst["final"][k] - base[k]) <= TOL for k in ("tip_deg", "rotation_deg"))


def test_the_nominal_bends_are_the_final_objectives(client, worst: dict):
    nominal = client.post("/v1/optimise", json={}).json()
    for key in ("tip_back_deg", "toe_in_deg", "m1_Nmm", "m2_Nmm"):
        assert worst["robust"]["nominal_bends"][key] == pytest.approx(
            nominal["bends"][key], abs=1e-6
        )


def test_mean_square_over_custom_scenarios(client):
    scenarios = [
        {"mechanics": {"friction_coefficient": 0.1, "protraction_force_N": 1.5}},
        {"mechanics": {"friction_coefficient": 0.3, "protraction_force_N": 2.5}},
        {"brackets": {"molar_bracket_width_mm": 3.0}},
    ]
    body = {
        "objective": "robust",
        "robust_measure": "mean_square",
        "scenarios": scenarios,
        "case": {"steps": 1500},  # warmed up: a new step count compiles first
    }
    r = client.post("/v1/optimise", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    report = out["robust"]
    assert out["solver"]["success"], out["solver"]
    assert [s["scenario"] for s in report["scenarios"]] == scenarios

    def mean_square(key: str) -> float:
        return sum(
            s[key]["tip_deg"] ** 2 + s[key]["rotation_deg"] ** 2 for s in report["scenarios"]
        ) / len(scenarios)

    assert mean_square("robust") <= mean_square("nominal") + TOL
    assert out["solver"]["objective_value"] == pytest.approx(mean_square("robust"), rel=1e-9)
    for scenario, s in zip(scenarios, report["scenarios"], strict=True):
        case = {"steps": 1500, **scenario}
        final = _final(client, case, _angles(out["bends"]))
        assert abs(s["robust"]["tip_deg"] - final["tip_deg"]) <= TOL


@pytest.mark.parametrize(
    "scenarios, field, rule",
    [
        (
            [{}, {"mechanics": {"friction_coefficient": -0.1}}],
            "scenarios.1.mechanics.friction_coefficient",
            "greater_than_equal",
        ),
        ([{"wire": {"height_in": 0.023}}], "scenarios.0.wire.height_in", "wire_fits_slot"),
        (
            [{"loop": {"distance_from_molar_bracket_mm": 17.0}}],
            "scenarios.0.loop.distance_from_molar_bracket_mm",
            "loop_inside_span",
        ),
        ([{"steps": 100}], "scenarios.0.steps", "extra_forbidden"),
        ([{"mechanics": {"frictionn": 0.2}}], "scenarios.0.mechanics.frictionn", "extra_forbidden"),
        ([], "scenarios", "too_short"),
    ],
)
def test_a_bad_scenario_answers_422_naming_it(client, scenarios: list, field: str, rule: str):
    r = client.post("/v1/optimise", json={"objective": "robust", "scenarios": scenarios})
    assert r.status_code == 422, r.text
    assert r.json()["error"] == "validation_error"
    details = r.json()["details"]
    assert any(d["field"] == field and d["rule"] == rule for d in details), details


def test_scenarios_without_the_robust_objective_are_refused(client):
    r = client.post("/v1/optimise", json={"scenarios": [{}]})
    assert r.status_code == 422
    assert r.json()["details"][0]["rule"] == "scenarios_need_robust"


def test_too_many_scenarios_answer_limit_exceeded():
    client = TestClient(create_app(Settings(max_scenarios=3)))  # no lifespan, no pool
    r = client.post("/v1/optimise", json={"objective": "robust"})  # 5 default scenarios
    assert r.status_code == 422
    assert r.json()["error"] == "limit_exceeded"
    assert r.json()["details"][0] == {
        "field": "scenarios",
        "rule": "max_scenarios",
        "message": "5 scenarios is above the limit of 3 scenarios",
    }
    r = client.post("/v1/optimise", json={"objective": "robust", "scenarios": [{}, {}]})
    assert (r.status_code, r.json()["error"]) == (503, "unavailable")  # within: to the pool
