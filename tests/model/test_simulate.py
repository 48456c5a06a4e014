"""Public entry points and physics checks (the comparison with the paper: test_paper_validation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.forward.simulate import (
    loop_force_system,
    resolve_bends,
    simulate,
)
from solver.model.case import Case

DEFAULT = Case()
PLAY_TIP_DEG = math.degrees(0.004 * 25.4 / 4.0)  # (slot height - w) / W
PLAY_ROT_DEG = math.degrees(0.003 * 25.4 / 4.0)  # (slot depth - b) / W


@pytest.fixture(scope="module")
def no_bends():
    return simulate(DEFAULT)


# ----------------------------------------------------------------------------- interface


def test_history_sampling_includes_the_last_step(no_bends):
    assert [r.step for r in no_bends.history] == list(range(1, 1501))
    sampled = simulate(DEFAULT, history_every=7)
    steps = [r.step for r in sampled.history]
    assert steps[:3] == [7, 14, 21] and steps[-2:] == [1498, 1500]
    assert sampled.final == no_bends.final == no_bends.history[-1]
    assert not no_bends.closed_space and no_bends.closed_at_step is None
    assert no_bends.steps_completed == 1500 and no_bends.timing_ms > 0
    with pytest.raises(ValueError):
        simulate(DEFAULT, history_every=0)


def test_bends_as_moment_pairs_convert_with_the_element_length():
    case = Case.model_validate({"mechanics": {"bend_element_length_mm": 0.8}})
    section = case.section()
    m1, m2 = 200.0, 60.0
    tb, ti = resolve_bends(case, m1_Nmm=m1, m2_Nmm=m2)
    assert tb == pytest.approx(math.degrees(m1 * 0.8 / section.eiy_Nmm2), rel=1e-12)
    assert ti == pytest.approx(math.degrees(m2 * 0.8 / section.eiz_Nmm2), rel=1e-12)
    short = Case.model_validate({"mechanics": {"bend_element_length_mm": 0.8}, "steps": 50})
    by_moment = simulate(short, m1_Nmm=m1, m2_Nmm=m2)
    by_angle = simulate(short, tb, ti)
    assert by_moment.final == by_angle.final
    assert by_angle.m1_Nmm == pytest.approx(m1, rel=1e-12)
    with pytest.raises(ValueError):
        resolve_bends(case, tip_back_deg=3.0, m1_Nmm=10.0)


def test_space_closure_is_reported_and_the_history_truncated():
    case = Case.model_validate(
        {"loop": {"distance_from_molar_bracket_mm": 6.0, "diameter_mm": 2.0}}
    )
    result = simulate(case, history_every=10)
    limit = 6.0 - 1.0 - 2.0  # a - D/2 - W/2
    assert result.closed_space and 1 < result.closed_at_step <= 1500
    assert result.steps_completed == result.closed_at_step - 1
    assert result.history[-1] == result.final and result.final.step == result.steps_completed
    # The last step taken leaves the bracket short of the loop by less than one step's travel.
    assert 0.0 < limit - result.final.mesial_mm < 0.01
    assert all(np.isfinite(list(r.as_dict().values())).all() for r in result.history)


def test_loop_force_system():
    fs = loop_force_system(DEFAULT, 1.0)
    cw = np.array(fs.flexibility_matrix)
    assert cw.shape == (6, 6) and np.allclose(cw, cw.T)
    held = [fs.dof_names.index(n) for n in fs.stiffness_dofs]
    k = np.array(fs.stiffness_matrix)
    assert k @ cw[np.ix_(held, held)] == pytest.approx(np.eye(len(held)), abs=1e-9)
    assert fs.load_deflection_rate_N_per_mm > 0
    # Rotational compliance about y is the beam theory's (C + pi D) / (E Iy), C = 16.1 - 1.
    assert cw[4, 4] == pytest.approx((15.1 + math.pi * 3.0) / DEFAULT.section().eiy_Nmm2)
    with pytest.raises(ValueError):
        loop_force_system(DEFAULT, 7.0)


# ----------------------------------------------------------------------------- physics


def test_no_bends_tip_mesially_rotate_mesial_in_and_move_mesially(no_bends):
    f = no_bends.final
    assert f.tip_deg > 0 and f.rotation_deg > 0 and f.mesial_mm > 0
    assert 0 < f.net_force_N < DEFAULT.mechanics.protraction_force_N


def test_tip_back_moves_the_tip_distally_monotonically():
    tips = [simulate(DEFAULT, tb, 0.0).final.tip_deg for tb in (0.0, 4.0, 8.0, 12.0, 16.0, 20.0)]
    assert all(b < a for a, b in zip(tips, tips[1:], strict=False))
    assert tips[-1] < 0


def test_toe_in_moves_the_rotation_negative_monotonically():
    rots = [
        simulate(DEFAULT, 0.0, ti).final.rotation_deg for ti in (0.0, 4.0, 8.0, 12.0, 16.0, 20.0)
    ]
    assert all(b < a for a, b in zip(rots, rots[1:], strict=False))
    assert rots[-1] < 0


def test_halving_the_force_roughly_halves_the_tip_beyond_play(no_bends):
    # Not exactly 0.5: at half force the molar travels about half as far, so the final span
    # C is longer and the wire more compliant (ratio > 0.5); the friction load on the loop
    # and the tilt of P after extrusion do not scale linearly either. Tolerance 15 %.
    half = simulate(Case.model_validate({"mechanics": {"protraction_force_N": 1.0}})).final
    full = no_bends.final
    ratio_tip = (half.tip_deg - PLAY_TIP_DEG) / (full.tip_deg - PLAY_TIP_DEG)
    ratio_rot = (half.rotation_deg - PLAY_ROT_DEG) / (full.rotation_deg - PLAY_ROT_DEG)
    assert ratio_tip == pytest.approx(0.5, rel=0.15)
    assert ratio_rot == pytest.approx(0.5, rel=0.15)


TIP_RESIDUAL_TOLERANCE_DEG = 0.30
"""Largest measured tip residual against beam theory with play (0.23 deg) plus about 25 %."""
ROTATION_RESIDUAL_TOLERANCE_DEG = 0.20
"""Largest measured rotation residual (0.16 deg) plus about 25 %."""


@pytest.mark.parametrize("mu", [0.1, 0.15, 0.3])
def test_steady_tip_and_rotation_match_beam_theory_with_play(mu):
    """Paper equations 2-3 with play, at the final span C = C0 - mesial travel.

    The rollout differs from the cantilever formula through effects the formula leaves out,
    each estimated for the default case: the friction pulling the loop axially rotates the
    wire end by C[ry, Fx] * friction (about +0.8 deg of tip); once the molar has extruded
    about 1 mm, the pull P tilts gingivally (about -0.15 N) and the transverse force it
    balances rotates the wire end by about -1 deg; the tip lags the shrinking span by a few
    tenths of a degree (relaxation over some hundred steps). These partly cancel.

    Measured residuals (rollout minus formula, deg), mu = 0.1 / 0.15 / 0.3: tip -0.23 /
    -0.15 / +0.11, rotation -0.11 / -0.14 / -0.16. Tolerances: the largest measured residual
    plus about 25 %: 0.30 deg (tip) and 0.20 deg (rotation). Measured with planted bugs
    (benchmarks/mutations.py): the friction's axial feedback removed moves the tip residual
    to about -0.85 deg at every mu; the two slot plays swapped move it to -0.60 (mu = 0.1)
    and the rotation residual to +0.25; each fails here.
    """
    case = Case.model_validate({"mechanics": {"friction_coefficient": mu}})
    f = simulate(case).final
    section = case.section()
    la, ll, width, d = 7.3, 5.3, 4.0, 3.0
    force = 2.0 / (1.0 + 2.0 * mu * (la + ll) / width)
    span = 16.1 - f.mesial_mm
    tip = math.degrees(force * la * (span + math.pi * d) / section.eiy_Nmm2) + PLAY_TIP_DEG
    twist = (math.pi * d / 2) / section.gj_Nmm2
    rot = math.degrees(force * ll * ((span + math.pi * d / 2) / section.eiz_Nmm2 + twist))
    rot += PLAY_ROT_DEG
    assert f.tip_deg == pytest.approx(tip, abs=TIP_RESIDUAL_TOLERANCE_DEG)
    assert f.rotation_deg == pytest.approx(rot, abs=ROTATION_RESIDUAL_TOLERANCE_DEG)
    assert f.net_force_N == pytest.approx(force, rel=0.03)


# ----------------------------------------------------------------------------- rejections


def pdl_case(modulus_MPa: float) -> Case:
    return Case.model_validate({"molar": {"pdl": {"youngs_modulus_MPa": modulus_MPa}}})


@pytest.mark.parametrize("modulus", [5e-324, 1e-6, 1e-3, 0.01])
def test_a_pdl_far_too_soft_for_the_step_rule_is_rejected(modulus):
    # 5e-324: K underflows to singular; 1e-6 .. 0.01: each step overshoots (explicit steps
    # diverge); the answer must be a ValueError (the service's 422), never numbers.
    with pytest.raises(ValueError):
        simulate(pdl_case(modulus))


def test_the_default_step_rule_is_far_from_overshooting(no_bends):
    from solver.forward import rollout as ro
    from solver.model import parameters as prm

    p = prm.parameter_vector(DEFAULT)
    final, _ = ro.run(p, np.zeros(2), DEFAULT.steps)
    assert ro.overshoot_factor(p, np.zeros(2), final) < 0.5
