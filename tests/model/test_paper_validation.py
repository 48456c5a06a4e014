"""Validation against the paper's printed values (MODEL.md 2 and 3.7), at the paper's precision.

Every expected value here is printed in the paper (the seed text), not produced by this code.
Beam theory (equations 2 to 5) must reproduce the paper's table to the digits the paper
prints. The reduced-order model is compared with the paper's full FE model: the no-bend case
within MODEL.md's stated band, and the two bent cases (the FE's moment pairs 200 / 60 and
320 / 50 N mm) with today's gap written down and asserted as a bound a little above it, so
that a change that widens a gap fails (a change that narrows one should lower its bound).
The regression pins of the model's own output are elsewhere
(tests/service/test_headline_numbers.py).
"""

from __future__ import annotations

import math

import pytest

from solver.forward.simulate import simulate
from solver.model import beam
from solver.model.case import Case
from solver.validation import paper

# ----------------------------------------------------------------------------- beam theory


def _beam_case(**sections: dict) -> Case:
    """The paper's beam-theory inputs (C = 11.5 mm, the span at the end of its no-bend run)."""
    case: dict = {"brackets": {"interbracket_distance_mm": 11.5}}
    for name, values in sections.items():
        case.setdefault(name, {}).update(values)
    return Case.model_validate(case)


BASE = _beam_case()
MU_01 = _beam_case(mechanics={"friction_coefficient": 0.1})
MU_03 = _beam_case(mechanics={"friction_coefficient": 0.3})
W_3 = _beam_case(brackets={"molar_bracket_width_mm": 3.0})
D_0 = _beam_case(loop={"diameter_mm": 0.0})

# (label, case, fixed net force N, quantity, the paper's printed value, its last digit's unit)
PAPER_BEAM_VALUES = [
    ("base F/P", BASE, None, "net_force_ratio", 0.515, 0.001),
    ("base tip", BASE, None, "tip_deg", 8.9, 0.1),
    ("base rotation", BASE, None, "rotation_deg", 3.5, 0.1),
    ("mu=0.1 F/P", MU_01, None, "net_force_ratio", 0.61, 0.01),
    ("mu=0.1 tip", MU_01, None, "tip_deg", 10.6, 0.1),
    ("mu=0.3 F/P", MU_03, None, "net_force_ratio", 0.35, 0.01),
    ("mu=0.3 tip", MU_03, None, "tip_deg", 6.0, 0.1),
    ("W=3 F/P", W_3, None, "net_force_ratio", 0.44, 0.01),
    ("W=3 tip", W_3, None, "tip_deg", 7.7, 0.1),
    ("W=3 rotation", W_3, None, "rotation_deg", 3.0, 0.1),
    ("D=0 tip", D_0, None, "tip_deg", 4.9, 0.1),
    ("D=0 rotation", D_0, None, "rotation_deg", 1.8, 0.1),
    ("F=1N tip", BASE, 1.0, "tip_deg", 8.7, 0.1),
    ("F=1N rotation", BASE, 1.0, "rotation_deg", 3.4, 0.1),
]
"""The paper's beam-theory values (MODEL.md 2; F fixed at 1.0 N: the paper's discussion)."""

LAST_DIGIT_EXCEPTIONS = {"base F/P": 1.0}
"""Rows allowed a full unit of the paper's last digit instead of half: F/P =
1 / (1 + 2 * 0.15 * 12.6 / 4) = 0.51414, the paper prints 0.515 (0.86 of a unit off; the
paper's own inputs are rounded). Every other row rounds to the printed value."""


@pytest.mark.parametrize(
    "case,net_force_N,quantity,printed,unit",
    [row[1:] for row in PAPER_BEAM_VALUES],
    ids=[row[0] for row in PAPER_BEAM_VALUES],
)
def test_beam_theory_reproduces_the_papers_table(
    request, case, net_force_N, quantity, printed, unit
):
    label = request.node.callspec.id
    estimate = beam.estimate(case, net_force_N=net_force_N)
    allowed = LAST_DIGIT_EXCEPTIONS.get(label, 0.5) * unit
    assert abs(getattr(estimate, quantity) - printed) <= allowed + 1e-12


PAPER_PLAY_ROTATION_DEG = 1.2
"""The paper's slot play about z; (0.028 - 0.025) in * 25.4 / 4 mm = 0.0191 rad = 1.09 deg."""
PLAY_ROTATION_GAP_BOUND_DEG = 0.12
"""Measured gap 0.11 deg (the paper's arithmetic or rounding, MODEL.md 2)."""


def test_slot_play_beside_the_papers_printed_value():
    estimate = beam.estimate(BASE)
    assert estimate.play_rotation_deg == pytest.approx(math.degrees(0.003 * 25.4 / 4.0))
    assert abs(estimate.play_rotation_deg - PAPER_PLAY_ROTATION_DEG) <= PLAY_ROTATION_GAP_BOUND_DEG


# ----------------------------------------------------------------------------- the FE cases

FE_NO_BENDS = {"tip_deg": 9.6, "rotation_deg": 5.4, "mesial_mm": 4.6}
"""The paper's FE, no bends, N = 1500 (MODEL.md 3.7)."""
FE_NET_FORCE_N = 0.8
"""The paper: 'about 0.8 N in the translation phase whatever the bends'."""
NET_FORCE_GAP_BOUND_N = 0.25
"""Measured: the model's net force is 1.02 N in all three cases (gap 0.22 N)."""


@pytest.fixture(scope="module")
def moment_driven() -> dict[tuple[float, float], object]:
    """The model's final values driven by the FE's own moment pairs (h = 1 mm)."""
    case = Case()
    return {
        pair: simulate(case, m1_Nmm=pair[0], m2_Nmm=pair[1], history_every=case.steps).final
        for pair in ((0.0, 0.0), (200.0, 60.0), (320.0, 50.0))
    }


def test_no_bend_case_within_model_md_band(moment_driven):
    """MODEL.md 3.7: tip and rotation within about 2 deg, distance within about 15 %.
    Measured: +10.38 / +4.52 deg, 4.17 mm (gaps 0.78 deg, 0.88 deg, 9.4 %)."""
    f = moment_driven[(0.0, 0.0)]
    assert abs(f.tip_deg - FE_NO_BENDS["tip_deg"]) <= 2.0
    assert abs(f.rotation_deg - FE_NO_BENDS["rotation_deg"]) <= 2.0
    assert abs(f.mesial_mm - FE_NO_BENDS["mesial_mm"]) <= 0.15 * FE_NO_BENDS["mesial_mm"]


def test_bodily_fe_case_200_60_gap_is_bounded(moment_driven):
    """FE at m1 / m2 = 200 / 60 N mm: tip and rotation 'under 1 deg', about 2.0 mm.

    Measured: tip +0.74 deg (inside the FE's bound), rotation +3.13 deg (2.13 deg beyond
    it: the missing m1-to-rotation path of MODEL.md 5.1), 2.71 mm (0.71 mm more)."""
    f = moment_driven[(200.0, 60.0)]
    assert abs(f.tip_deg) < 1.0
    assert abs(f.rotation_deg) - 1.0 <= 2.3
    assert abs(f.mesial_mm - 2.0) <= 0.8


def test_distal_tip_fe_case_320_50_gap_is_bounded(moment_driven):
    """FE at m1 / m2 = 320 / 50 N mm: tip -4.9 deg, rotation -1.5 deg.

    Measured: tip -4.89 deg (gap 0.01), rotation +3.65 deg (gap 5.15, the wrong sign)."""
    f = moment_driven[(320.0, 50.0)]
    assert abs(f.tip_deg - (-4.9)) <= 0.1
    assert abs(f.rotation_deg - (-1.5)) <= 5.3


def test_net_force_gap_is_bounded(moment_driven):
    for pair, f in moment_driven.items():
        assert abs(f.net_force_N - FE_NET_FORCE_N) <= NET_FORCE_GAP_BOUND_N, pair


def test_the_reported_fe_table_holds_the_papers_numbers():
    """``solver.validation.paper`` (what ``loopbend validate`` prints) carries the paper's
    values as MODEL.md 3.7 gives them."""
    rows = {label: row for label, *row in paper.MOMENT_CASES}
    assert rows["none"] == [0.0, 0.0, 9.6, 5.4, 4.6, 0.8]
    assert rows["200 / 60"] == [200.0, 60.0, None, None, 2.0, 0.8]
    assert rows["320 / 50"] == [320.0, 50.0, -4.9, -1.5, None, 0.8]
    assert paper.FE_LEG_ANGLES_DEG == {(200.0, 60.0): (11.5, 9.9), (320.0, 50.0): (14.2, 18.7)}


def test_the_angle_driven_table_no_bend_row_is_in_the_band():
    """``validate_against_paper`` (the angle-driven table): its no-bend row carries the FE's
    printed values and the model lands in MODEL.md's band."""
    row = paper.validate_against_paper()[0]
    assert (row.paper_tip_deg, row.paper_rotation_deg, row.paper_mesial_mm) == (9.6, 5.4, 4.6)
    assert abs(row.model_tip_deg - FE_NO_BENDS["tip_deg"]) <= 2.0
    assert abs(row.model_rotation_deg - FE_NO_BENDS["rotation_deg"]) <= 2.0
    assert abs(row.model_mesial_mm - FE_NO_BENDS["mesial_mm"]) <= 0.15 * FE_NO_BENDS["mesial_mm"]
