"""POST /v1/map and /v1/map/plot: points equal /v1/simulate, the figure, the limits."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from app.main import create_app
from app.settings import Settings
from solver.figures.mapplot import ROTATION_LABEL, TIP_LABEL, UPRIGHT_LABEL

SVG = "{http://www.w3.org/2000/svg}"
TOL = 1e-9


pytestmark = pytest.mark.usefixtures("ready_client")


@pytest.fixture(scope="module")
def default_map(client) -> dict:
    r = client.post("/v1/map", json={})
    assert r.status_code == 200, r.text
    return r.json()


def _simulate(client, body: dict) -> dict:
    r = client.post("/v1/simulate", json={**body, "history_every": 100_000})
    assert r.status_code == 200, r.text
    return r.json()


def test_default_map_is_the_676_point_grid(default_map: dict):
    m = default_map
    assert m["points"] == 676 and m["axes"] == "angles"
    assert m["tip_back_deg"] == [float(v) for v in range(26)] == m["toe_in_deg"]
    for key in ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N", "steps_completed"):
        assert np.shape(m[key]) == (26, 26), key
    assert m["steps_requested"] == 1500 and not m["rejected"]
    assert any("1500" in a for a in m["assumptions"])
    assert m["threads"] == 2


@pytest.mark.parametrize("i, j", [(0, 0), (12, 5), (13, 5), (25, 25), (11, 10), (3, 21)])
def test_sampled_points_equal_simulate(client, default_map: dict, i: int, j: int):
    m = default_map
    bends = {"tip_back_deg": m["tip_back_deg"][i], "toe_in_deg": m["toe_in_deg"][j]}
    run = _simulate(client, {"bends": bends})
    for key in ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N"):
        assert abs(m[key][i][j] - run["final"][key]) <= TOL, key
    assert m["steps_completed"][i][j] == run["steps_completed"]
    assert m["closed_space"][i][j] == run["closed_space"]


def test_the_upright_count_matches_the_values(default_map: dict):
    tip, rot = np.array(default_map["tip_deg"]), np.array(default_map["rotation_deg"])
    expected = int(((np.abs(tip) <= 1.0) & (np.abs(rot) <= 1.0)).sum())
    assert default_map["upright_points"] == expected > 0


def test_a_moment_grid_equals_simulate_with_moment_pairs(client):
    body = {
        "case": {
            "steps": 400,
            "mechanics": {"friction_coefficient": 0.25, "bend_element_length_toe_mm": 2.0},
        },
        "grid": {
            "m1_Nmm": {"start": 0, "stop": 300, "step": 150},
            "m2_Nmm": {"start": 20, "stop": 60, "step": 40},
        },
    }
    r = client.post("/v1/map", json=body)
    assert r.status_code == 200, r.text
    m = r.json()
    assert m["axes"] == "moments" and m["m1_Nmm"] == [0.0, 150.0, 300.0]
    assert m["m2_Nmm"] == [20.0, 60.0]
    for i, m1 in enumerate(m["m1_Nmm"]):
        for j, m2 in enumerate(m["m2_Nmm"]):
            run = _simulate(client, {"case": body["case"], "bends": {"m1_Nmm": m1, "m2_Nmm": m2}})
            assert abs(m["tip_deg"][i][j] - run["final"]["tip_deg"]) <= TOL
            assert abs(m["rotation_deg"][i][j] - run["final"]["rotation_deg"]) <= TOL
            assert abs(m["tip_back_deg"][i] - run["bends"]["tip_back_deg"]) <= 1e-12


def test_closed_space_points_say_so(client):
    body = {
        "case": {"steps": 3000, "loop": {"distance_from_molar_bracket_mm": 6.0}},
        "grid": {
            "tip_back_deg": {"start": 0, "stop": 20, "step": 10},
            "toe_in_deg": {"start": 0, "stop": 0, "step": 1},
        },
    }
    m = client.post("/v1/map", json=body).json()
    assert any(any(row) for row in m["closed_space"])
    assert any("closed the space" in a for a in m["assumptions"])
    run = _simulate(client, {"case": body["case"]})
    assert m["steps_completed"][0][0] == run["steps_completed"] < 3000
    assert abs(m["mesial_mm"][0][0] - run["final"]["mesial_mm"]) <= TOL


@pytest.mark.parametrize(
    "grid, field, rule",
    [
        ({"tip_back_deg": {"start": 5, "stop": 1}}, "grid.tip_back_deg", "start_not_above_stop"),
        ({"tip_back_deg": {"step": 0}}, "grid.tip_back_deg.step", "greater_than"),
        ({"toe_in_deg": {"stop": 60}}, "grid.toe_in_deg.stop", "less_than_equal"),
        ({"m1_Nmm": {"start": 0}, "toe_in_deg": {}}, "grid", "angles_or_moments"),
        ({"kind": "angles", "m1_Nmm": {}}, "grid.m1_Nmm", "extra_forbidden"),
    ],
)
def test_bad_grids_answer_422_naming_the_field(client, grid: dict, field: str, rule: str):
    r = client.post("/v1/map", json={"grid": grid})
    assert r.status_code == 422, r.text
    details = r.json()["details"]
    assert any(d["field"].startswith(field) and d["rule"] == rule for d in details), details


def test_map_limits_answer_422_with_the_largest_allowed():
    client = TestClient(create_app(Settings(max_map_points=100, max_batch_steps=60_000)))
    r = client.post("/v1/map", json={})
    assert r.status_code == 422
    assert r.json()["error"] == "limit_exceeded"
    assert r.json()["details"][0] == {
        "field": "grid",
        "rule": "max_map_points",
        "message": "676 points is above the limit of 100 points per map",
    }
    small = {"tip_back_deg": {"stop": 8}, "toe_in_deg": {"stop": 8}}  # 81 points
    r = client.post("/v1/map", json={"grid": small})  # 81 x 1500 steps > 60,000
    detail = r.json()["details"][0]
    assert (r.status_code, detail["rule"]) == (422, "max_batch_steps")
    assert "at most 40 points" in detail["message"]
    r = client.post("/v1/map/plot", json={"grid": small, "case": {"steps": 700}})
    assert (r.status_code, r.json()["error"]) == (503, "unavailable")  # within: to the pool


def test_map_png_decodes_and_is_not_blank(client):
    r = client.post("/v1/map/plot", json={})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"
    image = Image.open(io.BytesIO(r.content))
    assert image.format == "PNG" and image.size == (900, 750)
    pixels = np.asarray(image.convert("RGB"), dtype=float)
    assert pixels.std() > 10.0
    blue = (np.abs(pixels - np.array([0x1F, 0x5F, 0xA8])).sum(axis=2) < 40).sum()
    red = (np.abs(pixels - np.array([0xC0, 0x39, 0x2B])).sum(axis=2) < 40).sum()
    assert blue > 200 and red > 200  # both zero contours are drawn


def test_map_svg_has_the_contour_and_marker_labels(client):
    r = client.post("/v1/map/plot", json={"format": "svg"})
    assert r.status_code == 200 and r.headers["content-type"] == "image/svg+xml"
    root = ET.fromstring(r.content)
    texts = " | ".join("".join(t.itertext()) for t in root.iter(f"{SVG}text"))
    for label in (
        TIP_LABEL,
        ROTATION_LABEL,
        UPRIGHT_LABEL,
        "tip = 0",
        "rotation = 0",
        "optimum (IPOPT",
        "beam theory",
        "paper FE, bodily: 11.5 / 9.9 deg",
        "paper FE, distal tip: 14.2 / 18.7 deg",
        "paper FE, no bends",
        "tip-back bend (deg; + opposes mesial crown tip)",
        "toe-in bend (deg; + opposes mesial-in rotation)",
    ):
        assert label in texts, label
    opt = client.post("/v1/optimise", json={}).json()["bends"]
    assert f"{opt['tip_back_deg']:.1f} / {opt['toe_in_deg']:.1f}" in texts


def test_moment_map_svg_marks_the_fe_moment_pairs(client):
    body = {
        "format": "svg",
        "mark_optimum": False,
        "case": {"steps": 300},
        "grid": {
            "m1_Nmm": {"start": 0, "stop": 400, "step": 50},
            "m2_Nmm": {"start": 0, "stop": 200, "step": 25},
        },
    }
    r = client.post("/v1/map/plot", json=body)
    assert r.status_code == 200, r.text
    texts = " | ".join("".join(t.itertext()) for t in ET.fromstring(r.content).iter(f"{SVG}text"))
    assert "paper FE, bodily: 200 / 60 N mm" in texts
    assert "m1 (N mm; + opposes mesial crown tip)" in texts
    assert "optimum" not in texts


def test_a_vanishing_step_is_a_limit_not_a_crash(client):
    grid = {
        "m1_Nmm": {"start": 0, "stop": 400, "step": 20},
        "m2_Nmm": {"start": 0, "stop": 400, "step": 5e-324},
    }
    r = client.post("/v1/map", json={"grid": grid})
    assert r.status_code == 422, r.text
    assert r.json()["details"][0]["rule"] == "max_map_points"
    r = client.post(
        "/v1/sweep", json={"vary": {"loop.diameter_mm": {"start": 0, "stop": 5, "step": 5e-324}}}
    )
    assert (r.status_code, r.json()["details"][0]["rule"]) == (422, "max_sweep_rows")


@pytest.mark.parametrize(
    "grid",
    [
        {"tip_back_deg": {"start": 10, "stop": 0, "step": 1}},
        {"kind": "angles", "tip_back_deg": {"start": 10, "stop": 0, "step": 1}},
        {"kind": "moments", "m1_Nmm": {"start": 10, "stop": 0, "step": 1}},
    ],
)
def test_a_reversed_range_is_the_only_error(client, grid: dict):
    r = client.post("/v1/map", json={"grid": grid})
    assert r.status_code == 422, r.text
    details = r.json()["details"]
    assert [d["rule"] for d in details] == ["start_not_above_stop"], details
    assert "Extra inputs" not in r.json()["message"]
