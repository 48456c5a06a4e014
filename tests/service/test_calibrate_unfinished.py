"""Calibration never looks finished when it is not: a run that closes the space is refused
naming its observation, a fit stopped by the time limit has no values, and bends not given
are in the caveats."""

from __future__ import annotations

import time

import httpx
import pytest

from app import budget
from app.errors import ServiceError
from app.schemas.calibrate import CalibrateRequest
from app.services.calibrate import calibrate
from tests.service.browser import served_app

CLOSE_LOOP = {"loop": {"distance_from_molar_bracket_mm": 7.0}}
"""A loop 7 mm from the molar bracket (3.5 mm of travel): without bends the space closes
within 1500 steps, not within 900 (both checked by /v1/simulate in the test)."""

FIT = {
    "observations": [
        {"label": "none", "bends": {}, "tip_deg": 9.6, "rotation_deg": 5.4},
        {
            "label": "FE 320/50",
            "bends": {"kind": "moments", "m1_Nmm": 320},
            "tip_deg": -4.9,
            "rotation_deg": -1.5,
        },
    ],
    "fit": ["friction_coefficient", "bend_element_length_tip_mm"],
}


def test_an_observation_whose_run_closes_the_space_is_named(client):
    run = client.post(
        "/v1/simulate", json={"case": {**CLOSE_LOOP, "steps": 1500}, "history_every": 1500}
    ).json()
    assert run["closed_space"], run  # the independent run: the space closes in 1500 steps
    closed_at = run["closed_at_step"]
    short = client.post(
        "/v1/simulate", json={"case": {**CLOSE_LOOP, "steps": 900}, "history_every": 900}
    ).json()
    assert not short["closed_space"]
    body = {
        "case": CLOSE_LOOP,
        "observations": [
            {"bends": {}, "steps": 900, "tip_deg": 5.0},
            {"bends": {}, "steps": 1500, "tip_deg": 8.0},
        ],
        "fit": ["friction_coefficient"],
    }
    r = client.post("/v1/calibrate", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["details"][0]
    assert (detail["field"], detail["rule"]) == ("observations.1.steps", "run_within_space")
    assert f"closes the space at step {closed_at} of 1500" in detail["message"]
    assert f"at most {closed_at - 1}" in detail["message"]
    body["observations"][1]["steps"] = closed_at - 1  # as the message says: now it fits
    assert client.post("/v1/calibrate", json=body).status_code == 200


def test_bends_not_given_are_caveats(client):
    r = client.post("/v1/calibrate", json=FIT)
    assert r.status_code == 200, r.text
    caveats = {(c["code"], c["field"]) for c in r.json()["caveats"]}
    assert ("observation_bends_empty", "observations.0.bends") in caveats
    assert ("bend_taken_as_zero", "observations.1.bends.m2_Nmm") in caveats
    assert r.json()["assumptions"]  # the deprecated list still answers


@pytest.mark.parametrize("background", [False, True])
def test_a_fit_stopped_by_the_time_limit_has_no_values(background):
    req = CalibrateRequest.model_validate(FIT)
    assert calibrate(req, max_wall_s=30.0)["solver"]["status"] == "converged"  # it can finish
    with budget.running(background), pytest.raises(ServiceError) as stopped:
        calibrate(req, max_wall_s=0.01)
    error = stopped.value
    assert (error.status, error.code) == (422, "fit_time_limit")
    assert "0.01 s time limit" in error.message and "no fitted values" in error.message
    assert ("POST /v1/jobs" in error.message) is not background


@pytest.mark.slow
def test_time_limit_over_http_then_as_a_job():
    with served_app(
        LOOPBEND_SOLVER_PROCESSES="1",
        LOOPBEND_IPOPT_MAX_WALL_S="0.01",
        LOOPBEND_JOB_IPOPT_MAX_WALL_S="60",
    ) as port:
        base = f"http://127.0.0.1:{port}"
        r = httpx.post(f"{base}/v1/calibrate", json=FIT, timeout=120)
        assert r.status_code == 422, r.text
        assert r.json()["error"] == "fit_time_limit" and "parameters" not in r.json()
        job = httpx.post(
            f"{base}/v1/jobs", json={"kind": "calibrate", "request": FIT}, timeout=60
        ).json()
        deadline = time.monotonic() + 120
        while (state := httpx.get(f"{base}/v1/jobs/{job['id']}").json())["status"] not in (
            "succeeded",
            "failed",
        ):
            assert time.monotonic() < deadline, state
            time.sleep(0.2)
        assert state["status"] == "succeeded", state
        assert state["result"]["solver"]["status"] == "converged"
