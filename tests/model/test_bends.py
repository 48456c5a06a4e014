"""Bends at the loop apex: angle/moment conversion and sign conventions."""

from __future__ import annotations

from math import cos, degrees, pi, radians, sin

import casadi as ca
import numpy as np
import pytest

from solver.model.bends import (
    angles_from_moments,
    bend_rotation_rad,
    case_angles_deg,
    case_bend_pair,
    moments_from_angles,
    unloaded_offset_mm,
)
from solver.model.case import Case

E_MPA = 200e3
W_MM, B_MM = 0.018 * 25.4, 0.025 * 25.4  # height along z, width along y
EIY = E_MPA * B_MM * W_MM**3 / 12  # 1011.44 N mm^2
EIZ = E_MPA * W_MM * B_MM**3 / 12  # 1951.06 N mm^2


def rot_y(angle):
    return np.array([[cos(angle), 0, sin(angle)], [0, 1, 0], [-sin(angle), 0, cos(angle)]])


def rot_z(angle):
    return np.array([[cos(angle), -sin(angle), 0], [sin(angle), cos(angle), 0], [0, 0, 1]])


def test_paper_tip_back_moment_in_degrees():
    """m1 = 200 N mm over h = 1 mm: 200 / 1011.44 rad = 11.33 deg.

    By hand: w = 0.4572 mm, b = 0.635 mm, b w^3 / 12 = 5.0572e-3 mm^4, EIy = 1011.44 N mm^2,
    200 / 1011.44 = 0.19774 rad = 11.33 deg.  MODEL.md 3.2 rounds this to 11.4 deg; the
    0.07 deg difference is rounding in the note, not a different section.
    """
    tip_back, toe_in = angles_from_moments(200.0, 60.0, EIY, EIZ, 1.0)
    assert tip_back == pytest.approx(11.33, abs=0.005)
    assert toe_in == pytest.approx(degrees(60.0 / EIZ), rel=1e-12)  # 1.76 deg, not 9.9
    assert toe_in == pytest.approx(1.762, abs=0.001)


def test_moments_from_angles_by_hand():
    m1, m2 = moments_from_angles(10.0, 5.0, EIY, EIZ, 2.0)
    assert m1 == pytest.approx(radians(10.0) * EIY / 2.0, rel=1e-14)
    assert m2 == pytest.approx(radians(5.0) * EIZ / 2.0, rel=1e-14)


def test_a_cases_bends_use_its_section_and_per_plane_element_lengths():
    """The default 0.018 x 0.025 in steel wire; h = 2 mm for the tip-back, 0.5 mm for the
    toe-in: m = beta E I / h by hand."""
    case = Case.model_validate(
        {"mechanics": {"bend_element_length_tip_mm": 2.0, "bend_element_length_toe_mm": 0.5}}
    )
    pair = case_bend_pair(case, 10.0, 5.0)
    assert (pair.tip_back_deg, pair.toe_in_deg) == (10.0, 5.0)
    assert pair.m1_Nmm == pytest.approx(radians(10.0) * EIY / 2.0, rel=1e-12)
    assert pair.m2_Nmm == pytest.approx(radians(5.0) * EIZ / 0.5, rel=1e-12)
    assert case_angles_deg(case, pair.m1_Nmm, pair.m2_Nmm) == pytest.approx((10.0, 5.0), rel=1e-12)


@pytest.mark.parametrize("h", [0.5, 1.0, 3.0])
def test_round_trip(h):
    for tb, ti in [(11.5, 9.9), (14.2, 18.7), (-3.0, 0.0), (0.0, 2.5)]:
        back = angles_from_moments(*moments_from_angles(tb, ti, EIY, EIZ, h), EIY, EIZ, h)
        assert back == pytest.approx((tb, ti), rel=1e-14, abs=1e-14)


def test_paper_pairs_share_no_single_element_length():
    """Implied h = angle EI / m for the paper's four pairs spans more than a factor 10."""
    pairs = [(200.0, 11.5, EIY), (60.0, 9.9, EIZ), (320.0, 14.2, EIY), (50.0, 18.7, EIZ)]
    implied = [radians(angle) * ei / m for m, angle, ei in pairs]
    assert implied[0] == pytest.approx(1.015, abs=0.002)
    assert max(implied) / min(implied) > 10.0


def test_bend_rotation_signs():
    """Tip-back is a rotation about -y, toe-in about +z (MODEL.md 1 and 3.2)."""
    np.testing.assert_array_equal(bend_rotation_rad(0.2, 0.1), [0.0, -0.2, 0.1])
    beta = bend_rotation_rad(0.2, 0.0)
    # A rotation about y of beta_y < 0 turns the crown axis (+z) distally (-x).
    assert (rot_y(beta[1]) @ [0, 0, 1])[0] < 0
    # Toe-in (about +z) turns the distal leg direction (-x) lingually (-y).
    assert (rot_z(bend_rotation_rad(0.0, 0.1)[2]) @ [-1, 0, 0])[1] < 0


@pytest.mark.parametrize("xb", [-1.0, 0.0, 4.6])
def test_offset_matches_rotation_matrix(xb):
    """Offset of the bracket point: (R - I)(r_b - r_k) to first order in the angles."""
    a, d = 10.5, 3.0
    tb, ti = 2e-4, 1e-4
    lever = np.array([xb - a, 0.0, d])  # r_b - r_k, r_k = (a, 0, -D)
    exact = (rot_z(ti) @ rot_y(-tb) - np.eye(3)) @ lever
    got = unloaded_offset_mm(xb, a, d, bend_rotation_rad(tb, ti))
    second_order = (tb + ti) ** 2 * np.linalg.norm(lever)  # 1e-6 mm, offsets ~1e-3 mm
    np.testing.assert_allclose(got, exact, rtol=0.0, atol=second_order)


def test_tip_back_moves_bracket_point_gingivally():
    """xb = 0, a = 10.5, D = 3, tip-back 0.01 rad: z offset -0.105 mm, x offset -0.03 mm."""
    off = unloaded_offset_mm(0.0, 10.5, 3.0, bend_rotation_rad(0.01, 0.0))
    np.testing.assert_allclose(off, [-0.03, 0.0, -0.105], rtol=1e-12)
    toe = unloaded_offset_mm(0.0, 10.5, 3.0, bend_rotation_rad(0.0, 0.01))
    np.testing.assert_allclose(toe, [0.0, -0.105, 0.0], rtol=1e-12)  # lingual


def test_casadi_symbols():
    tb, ti, xb, a, d = (ca.SX.sym(n) for n in ("tb", "ti", "xb", "a", "d"))
    offset = unloaded_offset_mm(xb, a, d, bend_rotation_rad(tb, ti))
    m1, m2 = moments_from_angles(tb, ti, EIY, EIZ, 1.0)
    f = ca.Function("bend", [tb, ti, xb, a, d], [offset, bend_rotation_rad(tb, ti), m1, m2])
    vals = (0.03, -0.02, 2.3, 10.5, 3.0)
    off, beta, m1v, m2v = f(*vals)
    expected = unloaded_offset_mm(2.3, 10.5, 3.0, bend_rotation_rad(0.03, -0.02))
    np.testing.assert_allclose(np.array(off).ravel(), expected, rtol=1e-14)
    np.testing.assert_allclose(np.array(beta).ravel(), [0.0, -0.03, -0.02], rtol=1e-14)
    assert float(m1v) == pytest.approx(0.03 * pi / 180 * EIY, rel=1e-14)
    assert float(m2v) == pytest.approx(-0.02 * pi / 180 * EIZ, rel=1e-14)
    # Offset = (-tb D, ti (xb - a), tb (xb - a)) by hand, so its Jacobian is constant.
    jac = ca.Function("j", [tb, ti, xb, a, d], [ca.jacobian(offset, ca.vertcat(tb, ti))])
    np.testing.assert_allclose(
        np.array(jac(*vals)), [[-3.0, 0.0], [0.0, 2.3 - 10.5], [2.3 - 10.5, 0.0]], rtol=1e-14
    )
