"""Sensitivity of the optimal bends (MODEL.md 5.4): the implicit-function derivatives
against central differences of repeated inverse solves, and the uncertainty box."""

from __future__ import annotations

import numpy as np
import pytest

from solver.model.case import Case
from solver.solves import bend_sensitivity as bs
from solver.solves import catalogue as cat
from solver.solves import inverse

KEYS = ("m1_Nmm", "m2_Nmm", "tip_back_deg", "toe_in_deg")


@pytest.fixture(scope="module")
def optimum():
    case = Case()
    r = inverse.optimise(case)
    assert r.success
    return case, r, bs.derivatives(case, (r.m1_Nmm, r.m2_Nmm))


@pytest.mark.parametrize("name", cat.NAMES)
def test_derivatives_match_central_differences_of_repeated_solves(optimum, name):
    case, _, d = optimum
    value = cat.values(case)[cat.INDEX[name]]
    h = 1e-4 * (value - cat.ORIGIN[cat.INDEX[name]])  # the signed angles: 0.009 deg
    up = inverse.optimise(cat.with_values(case, {name: value + h}))
    down = inverse.optimise(cat.with_values(case, {name: value - h}))
    assert up.success and down.success
    for group in (KEYS[:2], KEYS[2:]):
        scale = max(abs((getattr(up, k) - getattr(down, k)) / (2 * h)) for k in group)
        scale = max(scale, max(abs(getattr(d, k)[name]) for k in group))
        scale = max(scale, 1e-6)  # angles do not depend on h: exact zero against FD noise
        for key in group:
            fd = (getattr(up, key) - getattr(down, key)) / (2 * h)
            assert abs(getattr(d, key)[name] - fd) <= 1e-4 * scale, (key, fd)


def test_element_lengths_leave_the_angles_and_scale_the_moments(optimum):
    case, r, d = optimum
    assert d.m1_Nmm["bend_element_length_tip_mm"] == pytest.approx(-r.m1_Nmm / 1.0, rel=1e-9)
    assert d.m2_Nmm["bend_element_length_toe_mm"] == pytest.approx(-r.m2_Nmm / 1.0, rel=1e-9)
    assert abs(d.tip_back_deg["bend_element_length_tip_mm"]) < 1e-9


def test_uncertainty_corners_and_linearised_range(optimum):
    case, r, d = optimum
    box = {"friction_coefficient": (0.1, 0.3)}
    u = bs.uncertainty(case, d, r.tip_back_deg, r.toe_in_deg, (r.m1_Nmm, r.m2_Nmm), box)
    assert u.sampling == "corners" and len(u.points) == 2
    # linear in friction: the range ends are the derivative times the distances to the ends
    g = d.tip_back_deg["friction_coefficient"]
    ends = sorted([r.tip_back_deg + g * (0.1 - 0.15), r.tip_back_deg + g * (0.3 - 0.15)])
    assert (u.tip_back_deg.low, u.tip_back_deg.high) == pytest.approx(tuple(ends), rel=1e-12)
    # the verified runs: friction above the nominal leaves the molar distally tipped
    by_mu = {p.parameters["friction_coefficient"]: p for p in u.points}
    assert by_mu[0.3].final_tip_deg < 0 < by_mu[0.1].final_tip_deg


def test_linearised_range_is_first_order_accurate(optimum):
    """A small box: the range ends match re-solved optima up to second-order terms."""
    case, r, d = optimum
    for half in (0.01, 0.005):
        box = {"friction_coefficient": (0.15 - half, 0.15 + half)}
        u = bs.uncertainty(case, d, r.tip_back_deg, r.toe_in_deg, (r.m1_Nmm, r.m2_Nmm), box)
        resolved = [
            inverse.optimise(cat.with_values(case, {"friction_coefficient": mu}))
            for mu in box["friction_coefficient"]
        ]
        tips = sorted(x.tip_back_deg for x in resolved)
        err = max(abs(tips[0] - u.tip_back_deg.low), abs(tips[1] - u.tip_back_deg.high))
        shift = abs(d.tip_back_deg["friction_coefficient"]) * half
        assert err < 0.2 * shift * (half / 0.01)  # shrinks like half^2


def test_more_than_three_parameters_are_sampled():
    names = ["friction_coefficient", "pdl_youngs_modulus_MPa", "cr_apical_mm", "cr_lingual_mm"]
    sampling, points = bs.box_points({n: (1.0, 2.0) for n in names})
    assert sampling == "halton" and len(points) == bs.SAMPLED_POINTS
    assert bs.box_points({n: (1.0, 2.0) for n in names[:3]})[0] == "corners"
    arr = np.array([[p[n] for n in names] for p in points])
    assert np.all((arr >= 1.0) & (arr <= 2.0))
