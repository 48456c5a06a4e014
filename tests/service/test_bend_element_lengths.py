"""Per-plane bend element lengths: old bodies with one length keep working (MODEL.md 3.2)."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.usefixtures("ready_client")


def _bends(client, mechanics: dict) -> dict:
    """The bends /v1/simulate answers for moment pairs of 100 N mm under ``mechanics``."""
    r = client.post(
        "/v1/simulate",
        json={
            "case": {"mechanics": mechanics},
            "bends": {"m1_Nmm": 100.0, "m2_Nmm": 100.0},
            "history_every": 1500,
        },
    )
    assert r.status_code == 200, r.text
    return r.json()["bends"]


def test_old_bodies_with_one_element_length_set_both_planes(client):
    a = _bends(client, {"bend_element_length_mm": 2.0})
    b = _bends(client, {"bend_element_length_tip_mm": 2.0, "bend_element_length_toe_mm": 2.0})
    c = _bends(client, {"bend_element_length_mm": 2.0, "bend_element_length_toe_mm": 1.0})
    assert a == b
    # m h / (E Iy), Iy = b w^3 / 12 of the 0.018 x 0.025 in steel wire (E = 200 GPa)
    eiy = 200e3 * (0.025 * 25.4) * (0.018 * 25.4) ** 3 / 12.0
    assert a["tip_back_deg"] == pytest.approx(math.degrees(100.0 * 2.0 / eiy), rel=1e-9)
    assert c["tip_back_deg"] == a["tip_back_deg"]
    assert c["toe_in_deg"] == pytest.approx(a["toe_in_deg"] / 2.0, rel=1e-12)


def test_optimal_angles_do_not_depend_on_the_element_lengths(client):
    """The optimum is a pair of angles; h only converts them into moment pairs."""
    base = client.post("/v1/optimise", json={}).json()["bends"]
    per_plane = client.post(
        "/v1/optimise",
        json={
            "case": {
                "mechanics": {"bend_element_length_tip_mm": 2.0, "bend_element_length_toe_mm": 0.5}
            }
        },
    ).json()["bends"]
    assert per_plane["tip_back_deg"] == pytest.approx(base["tip_back_deg"], rel=1e-6)
    assert per_plane["toe_in_deg"] == pytest.approx(base["toe_in_deg"], rel=1e-6)
    assert per_plane["m1_Nmm"] == pytest.approx(base["m1_Nmm"] / 2.0, rel=1e-6)
    assert per_plane["m2_Nmm"] == pytest.approx(base["m2_Nmm"] * 2.0, rel=1e-6)
