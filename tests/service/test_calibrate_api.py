"""POST /v1/calibrate and the sensitivity / uncertainty of /v1/optimise over HTTP."""

from __future__ import annotations

import copy

import pytest

from app.schemas import CALIBRATE_EXAMPLES, CATALOGUE_NAMES
from app.services.calibrate import MAX_OBSERVATIONS

PAPER_FE = CALIBRATE_EXAMPLES["paper_fe_moments"]["value"]
FE_BODY = {
    **copy.deepcopy(PAPER_FE),
    # the last parameter in the object form of ``fit``, with bounds
    "fit": [*PAPER_FE["fit"][:2], {"name": "bend_element_length_toe_mm", "low": 0.1, "high": 10.0}],
}


def _error(response, status=422):
    assert response.status_code == status, response.text
    body = response.json()
    return body["error"], {(d["field"], d["rule"]) for d in body["details"]}


pytestmark = pytest.mark.usefixtures("ready_client")


@pytest.fixture(scope="module")
def calibrated(client):
    r = client.post("/v1/calibrate", json=FE_BODY)
    assert r.status_code == 200, r.text
    return r.json()


def test_calibration_answer_is_complete(calibrated):
    names = [p["name"] for p in calibrated["parameters"]]
    assert names == [
        "friction_coefficient",
        "bend_element_length_tip_mm",
        "bend_element_length_toe_mm",
    ]
    for p in calibrated["parameters"]:
        assert p["interval_95"]["low"] < p["value"] < p["interval_95"]["high"]
        assert p["standard_error"] > 0
    assert calibrated["correlation"]["names"] == names
    assert len(calibrated["residuals"]) == 5
    assert calibrated["solver"]["status"] in {"converged", "bound_limited"}
    assert "identifiable" in calibrated["identifiability"]


def test_calibrated_case_is_accepted_unchanged_and_reproduces_the_residuals(client, calibrated):
    assert FE_BODY["observations"][1]["bends"] == {
        "kind": "moments",
        "m1_Nmm": 320.0,
        "m2_Nmm": 50.0,
    }
    case = calibrated["case"]
    fitted = {p["name"]: p["value"] for p in calibrated["parameters"]}
    assert case["mechanics"]["bend_element_length_toe_mm"] == fitted["bend_element_length_toe_mm"]
    sim = client.post(
        "/v1/simulate",
        json={
            "case": case,
            "bends": {"m1_Nmm": 320.0, "m2_Nmm": 50.0},
            "history_every": case["steps"],
        },
    )
    assert sim.status_code == 200, sim.text
    model = {x["quantity"]: x["model"] for x in calibrated["residuals"] if x["observation"] == 1}
    assert sim.json()["final"]["tip_deg"] == pytest.approx(model["tip_deg"], abs=1e-9)
    assert sim.json()["final"]["rotation_deg"] == pytest.approx(model["rotation_deg"], abs=1e-9)
    opt = client.post("/v1/optimise", json={"case": case})
    assert opt.status_code == 200, opt.text


@pytest.mark.parametrize(
    "body, field, rule",
    [
        ({"observations": [], "fit": ["friction_coefficient"]}, "observations", "too_short"),
        ({"observations": [{"tip_deg": 1.0}], "fit": ["stiffness"]}, "fit.0", "unknown_parameter"),
        (
            {"observations": [{"tip_deg": 1.0}], "fit": [{"name": "stiffness"}]},
            "fit.0.name",
            "literal_error",
        ),
        (
            {"observations": [{"bends": {"tip_back_deg": 3.0}}], "fit": ["friction_coefficient"]},
            "observations.0",
            "observed_quantity_required",
        ),
        (
            {
                "observations": [{"tip_deg": 1.0}],
                "fit": [{"name": "friction_coefficient", "low": 0.2, "high": 0.4}],
            },
            "fit.0",
            "bounds_contain_start",
        ),
        (
            {
                "observations": [{"tip_deg": 1.0}],
                "fit": ["friction_coefficient"],
                "priors": {"cr_apical_mm": {"mean": 7.0, "sd": 1.0}},
            },
            "priors.cr_apical_mm",
            "prior_on_fitted_parameter",
        ),
        (
            {
                "observations": [{"tip_deg": [{"value": 1.0, "step": 2000}]}],
                "fit": ["friction_coefficient"],
            },
            "observations.0.tip_deg.0.step",
            "step_within_run",
        ),
    ],
)
def test_bad_calibration_bodies_name_the_field_and_rule(client, body, field, rule):
    code, details = _error(client.post("/v1/calibrate", json=body))
    assert code == "validation_error"
    assert (field, rule) in details, details


def test_more_than_fifty_observations_is_a_limit(client):
    body = {
        "observations": [{"tip_deg": 1.0}] * (MAX_OBSERVATIONS + 1),
        "fit": ["friction_coefficient"],
    }
    r = client.post("/v1/calibrate", json=body)
    code, details = _error(r)
    assert code == "limit_exceeded" and ("observations", "max_observations") in details
    assert str(MAX_OBSERVATIONS) in r.json()["message"]


def test_a_fit_held_by_a_bound_answers_200_with_success_false(client):
    body = {
        "observations": [{"tip_deg": 2.0, "mesial_mm": 2.0}],
        "fit": [{"name": "friction_coefficient", "low": 0.1, "high": 0.16}],
    }
    r = client.post("/v1/calibrate", json=body)
    assert r.status_code == 200, r.text
    solver = r.json()["solver"]
    assert solver["status"] == "bound_limited" and solver["success"] is False
    assert solver["active_bounds"] == ["friction_coefficient.high = 0.16"]
    assert r.json()["parameters"][0]["value"] == pytest.approx(0.16)


def test_optimise_with_sensitivity_and_uncertainty(client):
    plain = client.post("/v1/optimise", json={}).json()
    r = client.post(
        "/v1/optimise",
        json={
            "sensitivity": True,
            "uncertainty": {
                "friction_coefficient": {"low": 0.1, "high": 0.3},
                "cr_apical_mm": {"low": 6.5, "high": 8.0},
            },
        },
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["bends"] == plain["bends"]
    sens = body["sensitivity"]
    assert sens["available"] and set(sens["parameters"]) == set(CATALOGUE_NAMES)
    assert len(CATALOGUE_NAMES) == 9  # the catalogue with the two inclinations (issue 21)
    u = body["uncertainty"]
    assert u["sampling"] == "corners" and len(u["points"]) == 4
    tb = u["tip_back_deg"]
    assert tb["low"] < tb["recommended"] == plain["bends"]["tip_back_deg"] < tb["high"]
    assert all(p["final_tip_deg"] is not None for p in u["points"])


def test_uncertainty_of_four_parameters_is_sampled(client):
    box = {
        n: {"low": lo, "high": hi}
        for n, lo, hi in [
            ("friction_coefficient", 0.1, 0.3),
            ("pdl_youngs_modulus_MPa", 0.1, 0.2),
            ("cr_apical_mm", 6.5, 8.0),
            ("protraction_force_N", 1.5, 2.5),
        ]
    }
    u = client.post("/v1/optimise", json={"uncertainty": box}).json()["uncertainty"]
    assert u["sampling"] == "halton" and len(u["points"]) == 64


@pytest.mark.parametrize(
    "body, field, rule",
    [
        ({"objective": "trajectory", "sensitivity": True}, "sensitivity", "needs_final_objective"),
        (
            {"uncertainty": {"friction_coefficient": {"low": 0.3, "high": 0.1}}},
            "uncertainty.friction_coefficient",
            "low_not_above_high",
        ),
        (
            {"uncertainty": {"cr_apical_mm": {"low": 0.2, "high": 8.0}}},
            "uncertainty.cr_apical_mm.low",
            "within_case_limits",
        ),
    ],
)
def test_bad_optimise_checks_name_the_field_and_rule(client, body, field, rule):
    code, details = _error(client.post("/v1/optimise", json=body))
    assert (field, rule) in details, details
