"""Moving anchorage and the other MODEL.md 5.2 mechanisms in the rollout: limits, momentum
balance, a second implementation, and exact derivatives with every mechanism on."""

from __future__ import annotations

import numpy as np
import pytest

from solver.forward import rollout as ro
from solver.forward import sensitivity
from solver.forward.reference import simulate_reference
from solver.forward.simulate import simulate
from solver.model import anchorage
from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.pdl import centre_of_resistance, film_stiffness_N_per_mm3, surface_stiffness

RECIPROCAL = {"anchorage": {"mode": "reciprocal"}}
EVERYTHING = {
    "anchorage": {"mode": "reciprocal"},
    "loop": {"helix_offset_mm": 0.635},
    "mechanics": {"bent_rest_shape": True},
    "molar": {"pdl_turns_with_tooth": True},
}
BENDS = np.array([0.2, 0.03])  # rad: about the paper's 200 / 60 N mm at h = 1 mm
ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


def _teeth(case: Case) -> list[anchorage.ToothRoot]:
    return [
        anchorage.ToothRoot(
            t.name, t.root_surface_area_mm2, t.root_length_mm, t.crown_length_mm, t.crown_width_mm
        )
        for t in case.anchorage.teeth
    ]


def test_paraboloid_roots_have_the_cited_areas_and_literature_centres_of_resistance():
    kn, ks = film_stiffness_N_per_mm3(0.13, 0.45, 0.2)
    for tooth in _teeth(Case()):
        q = anchorage.tooth_quadrature(tooth, np.zeros(3))
        assert q.area_mm2 == pytest.approx(tooth.root_surface_area_mm2, rel=1e-6)
        cr = centre_of_resistance(surface_stiffness(q, kn, ks), np.zeros(3))
        depth = -cr[2] / tooth.root_length_mm
        assert 0.33 <= depth <= 0.42  # single-rooted teeth: 33-42 % of the root (review)


def test_unit_compliance_is_the_sagittal_block_and_symmetric_positive_definite():
    case = Case.model_validate(RECIPROCAL)
    c = prm.anchorage_compliance(case)
    assert c.shape == (3, 3)
    assert c == pytest.approx(c.T, rel=1e-10, abs=1e-16)
    assert np.all(np.linalg.eigvalsh(c) > 0.0)
    k = anchorage.unit_stiffness(_teeth(case), np.array([16.1, 0.0, 0.0]), 0.13, 0.45, 0.2)
    assert np.linalg.inv(c) == pytest.approx(k[np.ix_([0, 2, 4], [0, 2, 4])], rel=1e-9)
    assert np.all(prm.anchorage_compliance(Case()) == 0.0)


def test_a_very_stiff_unit_reproduces_the_fixed_clamp():
    fixed = prm.parameter_vector(Case())
    stiff = prm.parameter_vector(Case.model_validate(RECIPROCAL))
    stiff[prm.PARAMS["anchorage_compliance"]] *= 1e-9
    _, out_fixed = ro.run(fixed, BENDS, 1500)
    _, out_stiff = ro.run(stiff, BENDS, 1500)
    assert np.abs(out_stiff[:, ro.OUTPUTS["anchorage_mesial_mm"]]).max() < 1e-6
    assert out_stiff[:, ANGLES] == pytest.approx(out_fixed[:, ANGLES], abs=1e-6)
    mesial = ro.OUTPUTS["mesial_mm"]
    assert out_stiff[:, mesial] == pytest.approx(out_fixed[:, mesial], abs=1e-6)


@pytest.mark.parametrize("overrides", [RECIPROCAL, EVERYTHING])
def test_momentum_balance_at_every_step(overrides):
    # The loads on the molar and on the unit (protraction force pair, friction and the wire's
    # loads carried to the clamp) sum to zero, forces and moments about the origin.
    p = prm.parameter_vector(Case.model_validate(overrides))
    loads: list = []
    simulate_reference(p, BENDS, 300, loads)
    assert len(loads) == 300
    for f_molar, m_molar, f_unit, m_unit in loads:
        assert np.abs(f_molar + f_unit).max() <= 1e-12 * np.abs(f_molar).max()
        lever_mm = 20.0  # moments are about the origin, within about 20 mm of every load
        scale = np.abs(m_molar).max() + lever_mm * np.abs(f_molar).max()
        assert np.abs(m_molar + m_unit).max() <= 1e-12 * scale
        assert abs(f_molar[0]) > 0.1  # not trivially zero


def test_the_unit_moves_distally_under_no_bends():
    result = simulate(Case.model_validate(RECIPROCAL), history_every=100)
    loss = [row.anchorage_mesial_mm for row in result.history]
    assert loss[-1] < -0.5
    assert all(b < a for a, b in zip(loss, loss[1:], strict=False))
    assert result.final.molar_to_anchorage_ratio == pytest.approx(
        result.final.mesial_mm / -result.final.anchorage_mesial_mm
    )
    assert simulate(Case(), history_every=1500).final.molar_to_anchorage_ratio is None


@pytest.mark.parametrize("overrides", [{}, EVERYTHING])
def test_casadi_rollout_matches_the_numpy_reference(overrides):
    p = prm.parameter_vector(Case.model_validate(overrides))
    final, out = ro.run(p, BENDS, 300)
    final_ref, out_ref = simulate_reference(p, BENDS, 300)
    scale = np.maximum(np.abs(out_ref).max(axis=0), 1.0)
    assert np.abs(out - out_ref).max(axis=0) / scale == pytest.approx(0.0, abs=1e-8)
    assert final == pytest.approx(final_ref, abs=1e-8)


@pytest.mark.parametrize("overrides", [{}, EVERYTHING])
def test_ad_derivatives_of_final_tip_and_rotation_match_central_differences(overrides):
    n = 1500
    p = prm.parameter_vector(Case.model_validate(overrides))
    _, jac = sensitivity.angles_and_jacobian_function(n, False)(p, BENDS)
    ad = np.asarray(jac)[:, -1].reshape(2, 2, order="F")  # rows tip, rotation; cols tb, ti
    _, jac_ad = ro.final_angles_jacobian_function(n, False)(p, BENDS)
    step = 1e-6
    fd = np.zeros((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = step
        plus = ro.run(p, BENDS + e, n)[1][-1, ANGLES]
        minus = ro.run(p, BENDS - e, n)[1][-1, ANGLES]
        fd[:, k] = (plus - minus) / (2 * step)
    assert ad == pytest.approx(fd, rel=1e-6)
    assert np.degrees(np.asarray(jac_ad)) == pytest.approx(fd, rel=1e-6)


def test_optimise_answer_with_every_mechanism_on_checked_by_the_numpy_reference():
    """The solve's bends (every mechanism on, 300 steps to keep the reference's Python loop
    short) through the NumPy reference, a second implementation: the molar ends upright,
    and the reported verification is what the reference computes."""
    from solver.solves import inverse

    case = Case.model_validate({**EVERYTHING, "steps": 300})
    result = inverse.optimise(case)
    assert result.status == "converged"
    bends = prm.bend_vector(result.tip_back_deg, result.toe_in_deg)
    _, out = simulate_reference(prm.parameter_vector(case), bends, case.steps)
    tip_deg, rotation_deg = out[-1, ANGLES]
    assert abs(tip_deg) < 1e-5 and abs(rotation_deg) < 1e-5
    assert result.verified.tip_deg == pytest.approx(tip_deg, abs=1e-6)
    assert result.verified.rotation_deg == pytest.approx(rotation_deg, abs=1e-6)
