"""Regression pins: the headline numbers (docs/VALIDATION.md's "Today's tables"), the model's
own output, to the digits printed.

These are NOT validation. The tables' numbers were printed by ``loopbend validate`` from this
very model, so the values below are the model's output from an earlier run, held fixed: a
change of the model that moves any printed digit fails here, and the tables must then be
updated with it. What these numbers are compared against
(the paper's printed values, with the known gaps bounded) is
tests/model/test_paper_validation.py. Each pin is computed through the service layer, the
code the routes and the command line call; the last test checks that the tables still print
these digits. The IPOPT iteration count is not pinned (it is no physical property and moves
with IPOPT's version): convergence and a sane upper bound are.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from app.services.beam import beam_job
from app.services.optimise import optimise_job
from app.services.simulate import simulate_job

TABLES = Path(__file__).resolve().parents[2] / "docs" / "VALIDATION.md"
"""Where the headline tables are printed (its "Today's tables")."""


def _case(**sections: dict) -> dict:
    case: dict = {"brackets": {"interbracket_distance_mm": 11.5}}
    for name, values in sections.items():
        case.setdefault(name, {}).update(values)
    return case


# Regression pins of VALIDATION.md "Beam theory: the moment arms": (case, net force, F/P, tip,
# rotation) as the model printed them; None = blank
BEAM_TABLE = [
    ("base", _case(), None, 0.514, 8.90, 3.50),
    ("mu=0.1", _case(mechanics={"friction_coefficient": 0.1}), None, 0.613, 10.62, None),
    ("mu=0.3", _case(mechanics={"friction_coefficient": 0.3}), None, 0.346, 5.99, None),
    ("W=3", _case(brackets={"molar_bracket_width_mm": 3.0}), None, 0.442, 7.66, 3.01),
    ("D=0", _case(loop={"diameter_mm": 0.0}), None, None, 4.89, 1.84),
    ("F=1N", _case(), 1.0, None, 8.65, 3.40),
]


@pytest.mark.parametrize(
    "case,net_force_N,ratio,tip,rotation",
    [row[1:] for row in BEAM_TABLE],
    ids=[row[0] for row in BEAM_TABLE],
)
def test_pinned_beam_table(case, net_force_N, ratio, tip, rotation):
    out = beam_job({"case": case, "net_force_N": net_force_N})
    if ratio is not None:
        assert round(out["net_force_ratio"], 3) == ratio
    assert round(out["tip_deg"], 2) == tip
    if rotation is not None:
        assert round(out["rotation_deg"], 2) == rotation


def test_pinned_beam_slot_play():
    out = beam_job({"case": _case()})
    assert (round(out["play_tip_deg"], 2), round(out["play_rotation_deg"], 2)) == (1.46, 1.09)


# Regression pins of VALIDATION.md "The model beside the paper's FE results": bends -> the model's
# tip, rotation, mesial (mm) as printed
FE_CASES = [
    ((0.0, 0.0), 10.38, 4.52, 4.17),
    ((11.5, 9.9), 1.60, -4.73, 2.09),
    ((14.2, 18.7), 0.78, -13.12, 1.18),
]


@pytest.mark.parametrize(
    "bends,tip,rotation,mesial", FE_CASES, ids=["no-bends", "11.5-9.9", "14.2-18.7"]
)
def test_pinned_fe_cases(bends, tip, rotation, mesial):
    body = {"bends": {"tip_back_deg": bends[0], "toe_in_deg": bends[1]}, "history_every": 1500}
    final = simulate_job(body)["final"]
    assert round(final["tip_deg"], 2) == tip
    assert round(final["rotation_deg"], 2) == rotation
    assert round(final["mesial_mm"], 2) == mesial


def test_pinned_no_bends_net_force():
    final = simulate_job({"history_every": 1500})["final"]
    assert round(final["net_force_N"], 2) == 1.02


def test_pinned_optimal_bends_final():
    out = optimise_job({})
    assert out["solver"]["status"] == "converged"
    assert 0 < out["solver"]["iterations"] <= 50  # converged, not a pinned IPOPT count
    bends = out["bends"]
    assert (round(bends["tip_back_deg"], 2), round(bends["toe_in_deg"], 2)) == (12.70, 5.05)
    assert (round(bends["m1_Nmm"]), round(bends["m2_Nmm"])) == (224, 172)
    assert abs(out["final"]["tip_deg"]) < 1e-9 and abs(out["final"]["rotation_deg"]) < 1e-9
    beam = out["beam_theory"]
    assert (round(beam["tip_back_deg"], 2), round(beam["toe_in_deg"], 2)) == (12.31, 5.33)


def test_pinned_optimal_bends_trajectory():
    out = optimise_job({"objective": "trajectory"})
    bends, final = out["bends"], out["final"]
    assert (round(bends["tip_back_deg"], 2), round(bends["toe_in_deg"], 2)) == (13.64, 5.42)
    assert (round(final["tip_deg"], 2), round(final["rotation_deg"], 2)) == (-0.72, -0.32)


def test_the_validation_tables_print_the_pinned_digits():
    text = TABLES.read_text()
    for row in (
        "| 0.514 (paper 0.515) | 8.90 (8.9) | 3.50 (3.5) |",
        "| 0.613 (0.61) | 10.62 (10.6) |",
        "| 0.346 (0.35) | 5.99 (6.0) |",
        "| 0.442 (0.44) | 7.66 (7.7) | 3.01 (3.0) |",
        "| 4.89 (4.9) | 1.84 (1.8) |",
        "| 8.65 (8.7) | 3.40 (3.4) |",
        "tip +10.38 deg, rotation +4.52 deg, 4.17 mm",
        "1.02 N",
        "tip +1.60 deg, rotation -4.73 deg, 2.09 mm",
        "tip +0.78 deg, rotation -13.12 deg, 1.18 mm",
        "12.70 (m1 = 224 N mm) | 5.05 (m2 = 172 N mm)",
        "| 13.64 | 5.42 | -0.72 / -0.32",
        "| 12.31 | 5.33 |",
    ):
        assert row in text, row
