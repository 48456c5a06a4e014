"""The catalogue's exact map theta -> rollout parameters against the case's own
``parameter_vector`` (an independent path: the film-law integral, the CR placement, the
moved substructure matrix), and its Jacobian against central differences."""

from __future__ import annotations

import numpy as np
import pytest

from solver.model import parameters as prm
from solver.model.case import Case
from solver.solves import catalogue as cat

SUBSTRUCTURE = [
    [700.0, 0, 0, 0, -1000.0, 0],
    [0, 600.0, 0, 800.0, 0, 0],
    [0, 0, 900.0, 0, 0, 0],
    [0, 800.0, 0, 9000.0, 0, 0],
    [-1000.0, 0, 0, 0, 12000.0, 0],
    [0, 0, 0, 0, 0, 8000.0],
]


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize(
    "seed, body",
    [
        (0, {}),
        (1, {}),
        (
            2,
            {
                "molar": {
                    "root": {"root_length_mm": 15.0, "trunk_length_mm": 4.0},
                    "pdl": {"thickness_mm": 0.25},
                }
            },
        ),
    ],
)
def test_map_equals_the_parameter_vector_of_the_changed_case(seed, body):
    case = Case.model_validate(body)
    mapping = cat.Mapping(case)
    spread = np.exp(0.3 * np.random.default_rng(seed).standard_normal(cat.N))
    theta = cat.ORIGIN + (mapping.theta_ref - cat.ORIGIN) * spread  # the signed angles too
    direct = prm.parameter_vector(cat.with_values(case, dict(zip(cat.NAMES, theta, strict=True))))
    mapped, _ = mapping.params(theta)
    assert _relative(mapped, direct) < 1e-12


def test_map_moves_a_callers_own_stiffness_to_the_new_centre_of_resistance():
    case = Case.model_validate({"molar": {"substructure_stiffness": SUBSTRUCTURE}})
    mapping = cat.Mapping(case)
    new = {"cr_apical_mm": 8.4, "cr_lingual_mm": 4.1, "friction_coefficient": 0.2}
    theta = mapping.theta_ref.copy()
    for name, value in new.items():
        theta[cat.INDEX[name]] = value
    direct = prm.parameter_vector(cat.with_values(case, new))
    mapped, _ = mapping.params(theta)
    assert _relative(mapped, direct) < 1e-12


def test_jacobian_matches_central_differences_of_the_parameter_vector():
    case = Case()
    mapping = cat.Mapping(case)
    theta = mapping.theta_ref
    _, jac = mapping.params(theta)
    for k, name in enumerate(cat.NAMES):
        h = 1e-6 * (theta[k] - cat.ORIGIN[k])
        up = prm.parameter_vector(cat.with_values(case, {name: theta[k] + h}))
        down = prm.parameter_vector(cat.with_values(case, {name: theta[k] - h}))
        fd = (up - down) / (2 * h)
        assert np.abs(jac[:, k] - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1e-9), name


def test_moment_bends_use_the_per_plane_element_lengths():
    case = Case.model_validate(
        {"mechanics": {"bend_element_length_tip_mm": 0.8, "bend_element_length_toe_mm": 2.5}}
    )
    mapping = cat.Mapping(case)
    s = case.section()
    bends, jac = mapping.bends(mapping.theta_ref, np.zeros(2), np.array([200.0, 60.0]))
    assert bends == pytest.approx([200.0 * 0.8 / s.eiy_Nmm2, 60.0 * 2.5 / s.eiz_Nmm2], rel=1e-14)
    assert jac[0, cat.H_TIP] == pytest.approx(200.0 / s.eiy_Nmm2)
    assert jac[1, cat.H_TOE] == pytest.approx(60.0 / s.eiz_Nmm2)
    angles, jac = mapping.bends(mapping.theta_ref, np.array([0.1, 0.2]), None)
    assert angles.tolist() == [0.1, 0.2] and not jac.any()


def test_default_bounds_come_from_the_case_schema():
    by_name = {p.name: p for p in cat.CATALOGUE}
    assert by_name["friction_coefficient"].default_bounds() == (0.0, 1.0)
    low, high = by_name["cr_apical_mm"].default_bounds()
    assert 0.5 < low < 0.5001 and high == 20.0  # gt 0.5: moved just inside
