"""The helix as a helix and the bent rest shape: flexibility against the frame FE, exact
reduction to the planar model, and the paper's angle reading against a moment-pair FE."""

from __future__ import annotations

import numpy as np
import pytest

from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.centerline import (
    cayley_minus_identity,
    flexibility_entries_general,
    flexibility_matrix_general,
)
from solver.model.section import Section
from solver.model.wire import WireGeometry, flexibility_matrix
from solver.validation.reading import leg_angles
from tests.model.frame_fe import (
    helix_centerline_nodes,
    moment_pair_leg_rotation,
    polyline_flexibility,
)

SECTION = Section.from_inches(0.018, 0.025, 200.0, 0.3)
RIGID = (SECTION.eiy_Nmm2, SECTION.eiz_Nmm2, SECTION.gj_Nmm2, SECTION.ea_N)
WIDTH_MM = 0.025 * 25.4
# (offset mm, beta rad): planar, helix, bent by the paper's 200/60 and 320/50 pairs (h = 1 mm),
# helix and bent together, and a kink with every component.
SHAPES = [
    (0.0, (0.0, 0.0, 0.0)),
    (WIDTH_MM, (0.0, 0.0, 0.0)),
    (0.0, (0.0, -0.198, 0.031)),
    (WIDTH_MM, (0.0, -0.316, 0.026)),
    (-WIDTH_MM, (0.02, -0.1, 0.1)),
]


def _rotation(beta) -> np.ndarray:
    return np.eye(3) + np.array(cayley_minus_identity(beta), dtype=float)


def test_cayley_rotation_is_orthogonal_and_second_order_exact():
    beta = np.array([0.03, -0.2, 0.05])
    r = _rotation(beta)
    assert r @ r.T == pytest.approx(np.eye(3), abs=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    theta = np.linalg.norm(beta)
    k = np.array([[0, -beta[2], beta[1]], [beta[2], 0, -beta[0]], [-beta[1], beta[0], 0]]) / theta
    exact = np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k
    assert np.abs(r - exact).max() < theta**3 / 6  # agrees to second order
    assert np.all(np.array(cayley_minus_identity((0.0, 0.0, 0.0))) == 0.0)


@pytest.mark.parametrize("offset, beta", SHAPES)
@pytest.mark.parametrize("xb", [0.0, 4.6])
def test_flexibility_matches_frame_fe_on_the_same_centerline(offset, beta, xb):
    model = flexibility_matrix_general(xb, 16.1, 10.5, 3.0, *RIGID, offset, beta)
    nodes, hints, i_b, _ = helix_centerline_nodes(xb, 16.1, 10.5, 3.0, offset, _rotation(beta))
    fe = polyline_flexibility(nodes, hints, i_b, SECTION.ea_N, SECTION.gj_Nmm2, *RIGID[:2])
    significant = np.abs(fe) > 1e-3 * np.sqrt(np.outer(np.diag(fe), np.diag(fe)))
    rel = np.abs(model - fe)[significant] / np.abs(fe)[significant]
    assert rel.max() < 1e-3, rel.max()
    assert np.abs(model - model.T).max() <= 1e-12 * np.abs(model).max()


def test_helix_and_bent_shape_couple_the_planes():
    planar = flexibility_matrix_general(0.0, 16.1, 10.5, 3.0, *RIGID)
    helix = flexibility_matrix_general(0.0, 16.1, 10.5, 3.0, *RIGID, WIDTH_MM)
    toe = flexibility_matrix_general(0.0, 16.1, 10.5, 3.0, *RIGID, 0.0, (0.0, 0.0, 0.05))
    assert planar[1, 0] == pytest.approx(0.0, abs=1e-15) and planar[5, 0] == 0.0
    assert abs(helix[5, 0]) > 1e-3 * np.sqrt(helix[5, 5] * helix[0, 0])  # rz / Fx
    assert abs(toe[2, 1]) > 1e-3 * np.sqrt(toe[1, 1] * toe[2, 2])  # uz / Fy


@pytest.mark.parametrize("xb", [-1.0, 0.0, 3.3, 7.0])
def test_planar_quadrature_is_the_closed_form(xb):
    geom = WireGeometry.from_section(SECTION, 16.1, 10.5, 3.0)
    closed = flexibility_matrix(xb, geom)
    general = flexibility_matrix_general(xb, 16.1, 10.5, 3.0, *RIGID)
    assert np.abs(general - closed).max() <= 1e-10 * np.abs(closed).max()


def test_zero_bends_and_zero_offset_reduce_exactly_to_todays_matrix():
    # The rollout adds (actual - planar) quadratures to the closed form: zero bit for bit.
    entries = tuple(ro.COMPLIANCE.values())
    planar = flexibility_entries_general(
        2.0, 16.1, 10.5, 3.0, *RIGID, 0.0, (0.0, 0.0, 0.0), entries
    )
    same = flexibility_entries_general(2.0, 16.1, 10.5, 3.0, *RIGID, 0.0, (0.0, -0.0, 0.0), entries)
    assert all(same[e] - planar[e] == 0.0 for e in entries)
    # And so the rollout's constants: bent shape on with zero bends, off with bends.
    derived = ro.derived_function()
    base = prm.parameter_vector(Case())
    bent = prm.parameter_vector(Case.model_validate({"mechanics": {"bent_rest_shape": True}}))
    layout = ro.constants_layout()
    cubic = np.concatenate([np.arange(99)[layout[ro.cubic_entry_name(k)]] for k in ro.COMPLIANCE])
    q_base = np.asarray(derived(base, np.array([0.2, 0.03]))).ravel()
    q_bent = np.asarray(derived(bent, np.zeros(2))).ravel()
    q_zero = np.asarray(derived(base, np.zeros(2))).ravel()
    assert np.array_equal(q_bent[cubic], q_zero[cubic])
    assert np.array_equal(q_base[cubic], q_zero[cubic])


def test_bent_rest_shape_changes_the_flexibility_with_the_bends():
    derived = ro.derived_function()
    bent = prm.parameter_vector(Case.model_validate({"mechanics": {"bent_rest_shape": True}}))
    layout = ro.constants_layout()
    k = layout[ro.cubic_entry_name("rz_Mz")]
    straight = np.asarray(derived(bent, np.zeros(2))).ravel()[k]
    tipped = np.asarray(derived(bent, np.array([0.3, 0.0]))).ravel()[k]
    assert np.abs(tipped - straight).max() > 1e-3 * np.abs(straight).max()


@pytest.mark.parametrize("offset", [0.0, WIDTH_MM])
@pytest.mark.parametrize("plane", ["tip_back", "toe_in"])
def test_leg_angle_reading_matches_a_moment_pair_frame_fe(offset, plane):
    # The paper's way: a moment pair across one element at the apex of the assembled wire
    # (clamped, held at the bracket without play), the rest shape straight.
    nodes, hints, i_b, legs = helix_centerline_nodes(0.0, 16.1, 10.5, 3.0, offset, np.eye(3))
    kink = 0.2  # rad
    eiy, eiz = RIGID[:2]
    beta = np.array([0.0, -kink, 0.0]) if plane == "tip_back" else np.array([0.0, 0.0, kink])
    # The pair that turns the loaded element by exactly beta (on the helix the element is
    # inclined, so the pair is not quite about y or z): M = (element's rotational
    # compliance)^-1 beta.
    i = legs[1]
    e1 = nodes[i] - nodes[i - 1]
    h = float(np.linalg.norm(e1))
    e1 /= h
    e2 = hints[i - 1] - np.dot(hints[i - 1], e1) * e1
    e2 /= np.linalg.norm(e2)
    lam = np.vstack([e1, e2, np.cross(e1, e2)])
    compliance = lam.T @ np.diag([h / SECTION.gj_Nmm2, h / eiy, h / eiz]) @ lam
    moment = np.linalg.solve(compliance, beta)
    fe, length = moment_pair_leg_rotation(
        nodes, hints, i_b, legs, moment, SECTION.ea_N, SECTION.gj_Nmm2, eiy, eiz
    )
    tight = Case.model_validate(
        {
            "brackets": {"slot_height_in": 0.018 + 1e-7, "slot_depth_in": 0.025 + 1e-7},
            "loop": {"helix_offset_mm": offset},
            "mechanics": {"bend_element_length_mm": length},
        }
    )
    m1 = kink * eiy / length if plane == "tip_back" else 0.0
    m2 = kink * eiz / length if plane == "toe_in" else 0.0
    reading = leg_angles(tight, m1, m2)
    model = np.radians([-reading.tip_back_deg, reading.toe_in_deg])
    own, other = (0, 1) if plane == "tip_back" else (1, 0)
    assert model[own] == pytest.approx(fe[1 + own], rel=2e-3)
    # The contact law is per plane (the helix's small cross-plane compliance is not reacted
    # at the bracket): the other plane's reading agrees to 0.3 % of the kink.
    assert model[other] == pytest.approx(fe[1 + other], abs=3e-3 * kink)
    # The reading is well below the kink: the bracket's reaction bends the turn back.
    assert abs(fe[1] if plane == "tip_back" else fe[2]) < 0.8 * kink
