"""Beam theory against the paper's printed numbers (MODEL.md section 2 table)."""

from __future__ import annotations

import math

import pytest

from solver.model.beam import estimate
from solver.model.case import Case


def paper_case(**sections: dict) -> Case:
    """The paper's beam-theory case (C = 11.5 mm) with overrides."""
    data: dict = {"brackets": {"interbracket_distance_mm": 11.5}}
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return Case.model_validate(data)


DECIMALS = {"net_force_ratio": 3, "tip_deg": 2, "rotation_deg": 2}
"""Decimals the paper's beam-theory table prints of each quantity."""

# (id, sections changed from the paper's case, fixed net force N, the values MODEL.md 2 tables)
PAPER_TABLE = [
    ("base", {}, None, {"net_force_ratio": 0.514, "tip_deg": 8.90, "rotation_deg": 3.50}),
    ("friction_0_1", {"mechanics": {"friction_coefficient": 0.1}}, None, {
        "net_force_ratio": 0.613, "tip_deg": 10.62,
    }),
    ("friction_0_3", {"mechanics": {"friction_coefficient": 0.3}}, None, {
        "net_force_ratio": 0.346, "tip_deg": 5.99,
    }),
    ("narrow_bracket", {"brackets": {"molar_bracket_width_mm": 3.0}}, None, {
        "net_force_ratio": 0.442, "tip_deg": 7.66, "rotation_deg": 3.01,
    }),
    ("no_loop", {"loop": {"diameter_mm": 0.0}}, None, {"tip_deg": 4.89, "rotation_deg": 1.84}),
    ("fixed_net_force", {}, 1.0, {"tip_deg": 8.65, "rotation_deg": 3.40}),
]  # fmt: skip
"""The base net force ratio rounds to 0.514 where the paper prints 0.515."""


@pytest.mark.parametrize(
    ("sections", "net_force_N", "expected"),
    [row[1:] for row in PAPER_TABLE],
    ids=[row[0] for row in PAPER_TABLE],
)
def test_paper_table(sections, net_force_N, expected):
    est = estimate(paper_case(**sections), net_force_N=net_force_N)
    for name, value in expected.items():
        assert round(getattr(est, name), DECIMALS[name]) == value, name


def test_play_angles():
    est = estimate(paper_case())
    assert math.radians(est.play_tip_deg) == pytest.approx(0.0254, abs=5e-5)
    assert round(est.play_tip_deg, 2) == 1.46
    # 0.003 in * 25.4 / 4 mm = 0.01905 rad exactly; the paper prints it as 0.0191
    assert math.radians(est.play_rotation_deg) == pytest.approx(0.003 * 25.4 / 4, rel=1e-12)
    assert abs(math.radians(est.play_rotation_deg) - 0.0191) <= 5e-5 + 1e-12
    assert round(est.play_rotation_deg, 2) == 1.09  # the paper prints 1.2


def test_suggested_bends_are_tip_and_rotation_with_play():
    """Hand computation of equations 2 and 3 plus the play, independent of solver.model.beam."""
    w, b = 0.018 * 25.4, 0.025 * 25.4
    e_mpa, g_mpa = 200e3, 200e3 / 2.6
    force = 2.0 / (1 + 2 * 0.15 * (7.3 + 5.3) / 4.0)
    tip = force * 7.3 * (11.5 + math.pi * 3) / (e_mpa * b * w**3 / 12)
    rot = (
        force
        * 5.3
        * (
            (11.5 + 1.5 * math.pi) / (e_mpa * w * b**3 / 12)
            + 1.5 * math.pi / (g_mpa * 0.181 * w * b**3)
        )
    )
    est = estimate(paper_case())
    assert est.suggested_tip_back_deg == pytest.approx(math.degrees(tip + 0.004 * 25.4 / 4))
    assert est.suggested_toe_in_deg == pytest.approx(math.degrees(rot + 0.003 * 25.4 / 4))


def test_section_matches_paper_moments_of_inertia():
    s = Case().section()
    assert s.iy_mm4 == pytest.approx(5.06e-3, rel=2e-3)
    assert s.iz_mm4 == pytest.approx(9.76e-3, rel=2e-3)
    assert s.ip_paper_mm4 == pytest.approx(21.2e-3, rel=2e-3)
    assert s.shear_modulus_MPa == pytest.approx(76.9e3, rel=1e-3)


def test_saint_venant_torsion_is_about_1_8_times_softer():
    paper = Case().section()
    sv = Case.model_validate({"wire": {"torsion_constant": "saint_venant"}}).section()
    assert 1.7 < paper.j_mm4 / sv.j_mm4 < 1.95


def test_tip_scales_with_force():
    """The paper: halving the applied force halves the angles (linear elasticity)."""
    full = estimate(paper_case())
    half = estimate(paper_case(mechanics={"protraction_force_N": 1.0}))
    assert half.tip_deg == pytest.approx(full.tip_deg / 2, rel=1e-12)
    assert half.rotation_deg == pytest.approx(full.rotation_deg / 2, rel=1e-12)
