"""The loop position is centre to centre, every answer says how much travel the case
allows before the bracket meets the loop, and an answer whose run got there early says so
(the optimiser's included: IPOPT converges on the molar at closure)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLOSING_CASE = {
    "wire": {"height_in": 0.019, "width_in": 0.025},
    "mechanics": {"protraction_force_N": 1.5, "friction_coefficient": 0.25},
    "loop": {"distance_from_molar_bracket_mm": 4.0},
}
"""The case of the report: the loop 4 mm (centre to centre) from the molar bracket."""
CLOSING_TRAVEL_MM = 4.0 - 3.0 / 2 - 4.0 / 2  # a - D/2 - W/2 with D = 3 mm, W = 4 mm


def test_an_optimisation_that_closes_the_space_says_so(client):
    r = client.post("/v1/optimise", json={"case": CLOSING_CASE})
    assert r.status_code == 200, r.text
    answer = r.json()
    bends = {k: answer["bends"][k] for k in ("tip_back_deg", "toe_in_deg")}
    check = client.post(
        "/v1/simulate", json={"case": CLOSING_CASE, "bends": bends, "history_every": 1500}
    ).json()
    assert check["closed_space"] and check["steps_completed"] < 1500  # what the report saw
    assert answer["closed_space"] is True
    assert answer["steps_completed"] == check["steps_completed"]
    assert answer["closed_at_step"] == check["closed_at_step"]
    assert answer["final"] == check["final"]
    assert any(f"step {check['closed_at_step']} of 1500" in w for w in answer["warnings"])
    assert "space closed" in answer["solver"]["message"]
    assert answer["travel_available_mm"] == pytest.approx(CLOSING_TRAVEL_MM, abs=1e-12)
    assert 0.0 < answer["final"]["mesial_mm"] <= CLOSING_TRAVEL_MM


def test_an_optimisation_that_uses_every_step_has_no_warning(client):
    answer = client.post("/v1/optimise", json={}).json()
    assert answer["closed_space"] is False and answer["closed_at_step"] is None
    assert answer["steps_completed"] == 1500 and answer["warnings"] == []
    assert "space closed" not in answer["solver"]["message"]


def test_a_simulation_that_closes_the_space_says_so(client):
    run = client.post("/v1/simulate", json={"case": CLOSING_CASE, "history_every": 1}).json()
    assert run["closed_space"] and run["steps_completed"] == run["closed_at_step"] - 1
    # the last history row is the last step taken, short of the travel available
    assert run["history"][-1]["step"] == run["steps_completed"]
    assert run["history"][-1]["mesial_mm"] <= run["travel_available_mm"]
    assert any(f"step {run['closed_at_step']} of 1500" in w for w in run["warnings"])


@pytest.mark.parametrize(
    "loop,width_mm",
    [({}, 4.0), ({"distance_from_molar_bracket_mm": 6.0, "diameter_mm": 2.0}, 3.0)],
)
def test_the_answer_says_how_much_travel_the_case_allows(client, loop, width_mm):
    case = {"loop": loop, "brackets": {"molar_bracket_width_mm": width_mm}}
    answer = client.post("/v1/simulate", json={"case": case, "history_every": 1500}).json()
    a = loop.get("distance_from_molar_bracket_mm", 10.5)
    d = loop.get("diameter_mm", 3.0)
    assert answer["travel_available_mm"] == pytest.approx(a - d / 2 - width_mm / 2, abs=1e-12)
    assert answer["final"]["mesial_mm"] < answer["travel_available_mm"]


def test_the_plot_marks_the_step_where_the_space_closed(client):
    body = {"case": CLOSING_CASE, "bends": {"tip_back_deg": 6.0, "toe_in_deg": 3.0}}
    run = client.post("/v1/simulate", json={**body, "history_every": 10}).json()
    assert run["closed_space"]
    svg = client.post("/v1/simulate/plot", json={**body, "history_every": 10, "format": "svg"}).text
    assert f"bracket met the loop at step {run['closed_at_step']}" in svg
    open_svg = client.post("/v1/simulate/plot", json={"history_every": 10, "format": "svg"}).text
    assert "bracket met the loop" not in open_svg


def test_the_loop_position_is_said_to_be_centre_to_centre_everywhere(client):
    page = client.get("/").text
    label = re.search(r'<label for="loop-distance">(.*?)</label>', page, re.S).group(1)
    assert "centre to centre" in " ".join(label.split()), label
    spec = client.app.openapi()["components"]["schemas"]["Loop"]["properties"]
    assert "centre to centre" in spec["distance_from_molar_bracket_mm"]["description"]
    guide = " ".join((ROOT / "docs" / "API.md").read_text().split())
    assert "`loop.distance_from_molar_bracket_mm` (a) is centre to centre" in guide
