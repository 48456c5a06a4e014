"""POST /v1/simulate, /v1/loop and /v1/optimise through the app and its worker pool."""

from __future__ import annotations

import math

import numpy as np
import pytest

E_MPA = 200e3
W_MM, B_MM = 0.018 * 25.4, 0.025 * 25.4
EIY = E_MPA * B_MM * W_MM**3 / 12
EIZ = E_MPA * W_MM * B_MM**3 / 12
GJ = E_MPA / 2.6 * 0.181 * W_MM * B_MM**3


def test_simulate_default_moves_the_molar_mesially_and_tips_it(client):
    r = client.post("/v1/simulate", json={"history_every": 100})
    assert r.status_code == 200
    body = r.json()
    final = body["final"]
    assert final["tip_deg"] > 0 and final["rotation_deg"] > 0 and final["mesial_mm"] > 0
    steps = [row["step"] for row in body["history"]]
    assert steps == list(range(100, 1501, 100))
    last = body["history"][-1]
    assert all(last[k] == pytest.approx(v) for k, v in final.items())
    assert body["bends"] == {
        "tip_back_deg": 0.0,
        "toe_in_deg": 0.0,
        "m1_Nmm": 0.0,
        "m2_Nmm": 0.0,
        "taken_as_zero": ["tip_back_deg", "toe_in_deg"],  # no bends given
    }


def test_bends_as_moments_equal_bends_as_angles(client):
    """m1 = beta E Iy / h (h = 1 mm): the two request forms are the same wire."""
    m1, m2 = 200.0, 60.0
    tb, ti = math.degrees(m1 / EIY), math.degrees(m2 / EIZ)
    a = client.post(
        "/v1/simulate", json={"bends": {"m1_Nmm": m1, "m2_Nmm": m2}, "history_every": 1500}
    ).json()
    b = client.post(
        "/v1/simulate",
        json={"bends": {"tip_back_deg": tb, "toe_in_deg": ti}, "history_every": 1500},
    ).json()
    assert a["bends"]["tip_back_deg"] == pytest.approx(tb, rel=1e-3)
    assert a["bends"]["toe_in_deg"] == pytest.approx(ti, rel=1e-3)
    for key in ("tip_deg", "rotation_deg", "mesial_mm"):
        assert a["final"][key] == pytest.approx(b["final"][key], rel=2e-3, abs=1e-3)


def test_loop_flexibility_diagonal_is_beam_theory(client):
    body = client.post("/v1/loop", json={"bracket_position_mm": 2.0}).json()
    cw = np.array(body["flexibility_matrix"])
    span = 16.1 - 2.0
    assert cw[4, 4] == pytest.approx((span + math.pi * 3.0) / EIY, rel=1e-9)
    assert cw[5, 5] == pytest.approx((span + math.pi * 1.5) / EIZ + math.pi * 1.5 / GJ, rel=1e-9)
    held = ["ux", "uy", "uz", "rx", "ry", "rz"]
    idx = [held.index(d) for d in body["stiffness_dofs"]]
    k = np.array(body["stiffness_matrix"])
    assert np.allclose(k @ cw[np.ix_(idx, idx)], np.eye(len(idx)), atol=1e-8)
    assert body["load_deflection_rate_N_per_mm"] > 0


def test_loop_position_at_the_loop_is_rejected(client):
    r = client.post("/v1/loop", json={"bracket_position_mm": 9.0})
    assert r.status_code == 422
    assert "bracket_position_mm" in r.json()["message"]


def test_optimise_default_is_bodily_and_verified(client):
    r = client.post("/v1/optimise", json={})
    assert r.status_code == 200
    body = r.json()
    assert body["solver"]["status"] == "converged" and body["solver"]["success"]
    assert abs(body["final"]["tip_deg"]) < 0.05 and abs(body["final"]["rotation_deg"]) < 0.05
    bends = body["bends"]
    assert bends["m1_Nmm"] == pytest.approx(math.radians(bends["tip_back_deg"]) * EIY, rel=1e-3)
    assert bends["m2_Nmm"] == pytest.approx(math.radians(bends["toe_in_deg"]) * EIZ, rel=1e-3)
    beam = client.post("/v1/beam", json={}).json()["suggested_bends"]
    assert body["beam_theory"] == pytest.approx(beam)
    again = client.post(
        "/v1/simulate",
        json={
            "bends": {"tip_back_deg": bends["tip_back_deg"], "toe_in_deg": bends["toe_in_deg"]},
            "history_every": 1500,
        },
    ).json()
    assert abs(again["final"]["tip_deg"]) < 0.05 and abs(again["final"]["rotation_deg"]) < 0.05


def test_optimise_bound_limited_is_200_with_the_bound(client):
    r = client.post("/v1/optimise", json={"bounds": {"toe_in_max_deg": 1.0}})
    assert r.status_code == 200
    solver = r.json()["solver"]
    assert solver["status"] == "bound_limited" and not solver["success"]
    assert any("toe_in_max_deg" in b for b in solver["active_bounds"])


def test_optimise_rejects_inverted_bounds(client):
    r = client.post(
        "/v1/optimise", json={"bounds": {"tip_back_min_deg": 20, "tip_back_max_deg": 10}}
    )
    assert r.status_code == 422
    assert "tip_back_min_deg" in r.json()["message"]


@pytest.mark.parametrize(
    "label,matrix,words",
    [
        ("non-symmetric", (np.eye(6) * 500 + np.triu(np.ones((6, 6)), 1)).tolist(), "symmetric"),
        ("indefinite", np.diag([600, 300, 150, -10, 8000, 3000]).tolist(), "positive definite"),
        ("wrong shape", np.eye(5).tolist(), "6x6"),
    ],
)
def test_own_stiffness_must_be_symmetric_positive_definite(client, label, matrix, words):
    r = client.post("/v1/simulate", json={"case": {"molar": {"substructure_stiffness": matrix}}})
    assert r.status_code == 422, label
    detail = r.json()["details"][0]
    assert detail["field"] == "case.molar.substructure_stiffness"
    assert words in detail["message"]


def test_own_stiffness_is_used_as_given(client):
    """A stiffer tooth (the default film law times 4) moves a quarter as far per step."""
    from solver.model.inputs import default_stiffness
    from tests.model.transport import stiffness_at_bracket_by_hand

    # The default film stiffness about the CR (0, -5.3, -7.3), carried to the bracket by a
    # hand-written G^T K G: a flipped shift in the service's own transport fails here.
    k_bracket = stiffness_at_bracket_by_hand(default_stiffness(), np.array([0.0, -5.3, -7.3]))
    k_bracket = 0.5 * (k_bracket + k_bracket.T)
    own = {
        "case": {"steps": 1, "molar": {"substructure_stiffness": (4 * k_bracket).tolist()}},
        "history_every": 1,
    }
    film = {"case": {"steps": 1}, "history_every": 1}
    a = client.post("/v1/simulate", json=own).json()["final"]
    b = client.post("/v1/simulate", json=film).json()["final"]
    assert a["mesial_mm"] == pytest.approx(b["mesial_mm"] / 4, rel=1e-6)
    assert a["tip_deg"] == pytest.approx(b["tip_deg"] / 4, rel=1e-6)


EVERY_MECHANISM = {
    "anchorage": {"mode": "reciprocal"},
    "loop": {"helix_offset_mm": 0.635},
    "mechanics": {"bent_rest_shape": True},
    "molar": {"pdl_turns_with_tooth": True},
}


def test_simulate_reports_the_anchorage_loss(client):
    body = {"case": {"anchorage": {"mode": "reciprocal"}}, "history_every": 500}
    r = client.post("/v1/simulate", json=body)
    assert r.status_code == 200, r.text
    final = r.json()["final"]
    assert final["anchorage_mesial_mm"] < 0.0  # distal: anchorage loss
    ratio = final["mesial_mm"] / -final["anchorage_mesial_mm"]
    assert final["molar_to_anchorage_ratio"] == pytest.approx(ratio)
    assert [row["anchorage_tip_deg"] for row in r.json()["history"]][-1] == final[
        "anchorage_tip_deg"
    ]
    fixed = client.post("/v1/simulate", json={"history_every": 1500}).json()["final"]
    assert fixed["anchorage_mesial_mm"] == 0.0 and fixed["molar_to_anchorage_ratio"] is None


def test_optimise_verifies_its_answer_with_every_mechanism_on(client):
    r = client.post("/v1/optimise", json={"case": EVERY_MECHANISM})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["solver"]["success"] is True
    check = client.post(
        "/v1/simulate",
        json={
            "case": EVERY_MECHANISM,
            "bends": {k: out["bends"][k] for k in ("tip_back_deg", "toe_in_deg")},
            "history_every": 1500,
        },
    ).json()["final"]
    assert abs(check["tip_deg"]) < 1e-6 and abs(check["rotation_deg"]) < 1e-6


def test_a_helix_offset_on_a_plain_wire_is_rejected(client):
    body = {"case": {"loop": {"diameter_mm": 0.0, "helix_offset_mm": 0.6}}}
    r = client.post("/v1/simulate", json=body)
    assert r.status_code == 422
    detail = r.json()["details"][0]
    assert detail["rule"] == "helix_needs_a_loop" and "helix_offset_mm" in detail["message"]
