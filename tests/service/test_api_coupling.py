"""Issue 21 through the service: both frames in every answer, objective_frame, the fitted
named case and the new fields' 422s."""

from __future__ import annotations

import math

import pytest

INCLINED = {"loop": {"inclination_deg": -15.0}, "molar": {"crown_inclination_deg": -20.0}}


def test_simulate_reports_the_tooth_frame_beside_the_occlusal_one(client):
    body = {"case": {**INCLINED, "steps": 300}, "bends": {"m1_Nmm": 200.0, "m2_Nmm": 60.0}}
    final = client.post("/v1/simulate", json=body).json()["final"]
    tau = math.radians(20.0)  # the tooth's axes: turned by minus the crown inclination
    tip, rot = final["tip_deg"], final["rotation_deg"]
    assert final["tip_tooth_deg"] == pytest.approx(math.cos(tau) * tip - math.sin(tau) * rot)
    assert final["rotation_tooth_deg"] == pytest.approx(math.sin(tau) * tip + math.cos(tau) * rot)
    plain = client.post("/v1/simulate", json={"case": {"steps": 300}}).json()["final"]
    assert plain["tip_tooth_deg"] == plain["tip_deg"]
    assert plain["rotation_tooth_deg"] == plain["rotation_deg"]


def test_optimise_drives_the_chosen_frame_to_zero(client):
    case = {**INCLINED, "steps": 300}
    body = {"case": case, "objective_frame": "tooth", "weights": {"tip": 1.0, "rotation": 4.0}}
    tooth = client.post("/v1/optimise", json=body).json()
    occlusal = client.post("/v1/optimise", json={**body, "objective_frame": "occlusal"}).json()
    assert tooth["solver"]["success"] and occlusal["solver"]["success"]
    for answer in (tooth, occlusal):
        f = answer["final"]
        assert abs(f["tip_tooth_deg"]) < 1e-3 and abs(f["rotation_tooth_deg"]) < 1e-3
        assert abs(f["tip_deg"]) < 1e-3 and abs(f["rotation_deg"]) < 1e-3


def test_objective_frame_with_robust_is_a_422_naming_the_field(client):
    r = client.post("/v1/optimise", json={"objective": "robust", "objective_frame": "tooth"})
    assert r.status_code == 422
    assert "objective_frame" in r.text


@pytest.mark.parametrize(
    "case, rule",
    [
        ({"loop": {"inclination_deg": 61.0}}, "inclination_deg"),
        ({"molar": {"crown_inclination_deg": -46.0}}, "crown_inclination_deg"),
        ({"loop": {"diameter_mm": 0.0, "inclination_deg": -10.0}}, "inclination_needs_a_loop"),
    ],
)
def test_bad_inclinations_are_422s(client, case, rule):
    r = client.post("/v1/simulate", json={"case": case})
    assert r.status_code == 422
    assert rule in r.text


def test_the_fitted_case_is_served_with_its_provenance_and_runs_as_given(client):
    r = client.get("/v1/cases/fe-fitted")
    assert r.status_code == 200
    named = r.json()
    prov = named["provenance"]
    fitted = {p["name"]: p for p in prov["fitted"]}
    assert set(fitted) == {
        "bend_element_length_tip_mm",
        "bend_element_length_toe_mm",
        "loop_inclination_deg",
    }
    case = named["case"]
    assert case["loop"]["inclination_deg"] == fitted["loop_inclination_deg"]["value"]
    assert len(prov["data"]) == 3 and prov["optimum"]["m1_Nmm"] > 0
    # The stored runs are forward runs of the stored case.
    run = prov["runs"][1]
    m1, m2 = prov["data"][1]["m1_m2_Nmm"]
    body = {"case": case, "bends": {"m1_Nmm": m1, "m2_Nmm": m2}, "history_every": case["steps"]}
    final = client.post("/v1/simulate", json=body).json()["final"]
    assert final["tip_deg"] == pytest.approx(run["tip_deg"], abs=1e-9)
    assert final["rotation_deg"] == pytest.approx(run["rotation_deg"], abs=1e-9)
