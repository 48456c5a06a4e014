"""One case's rollout parameter vector built by hand from MODEL.md's formulas.

The rollout and its NumPy reference both read ``solver.model.parameters.parameter_vector``,
so a wrong entry there (plays swapped, a PDL stiffness off, the CR misplaced) would pass
every rollout-against-reference test. Here the entries are constructed again from MODEL.md
1, 2, 3.1, 3.3 and 3.5 for a case that differs from the default in every input used, with
the PDL stiffness assembled point by point over the root surface (only the root's
quadrature points, normals and weights, the geometry input, come from the solver).
"""

from __future__ import annotations

import numpy as np
import pytest

from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.inputs import root_geometry
from solver.model.root import root_quadrature

MM_PER_IN = 25.4
CASE_FIELDS = {
    "brackets": {"interbracket_distance_mm": 15.0, "molar_bracket_width_mm": 3.5},
    "loop": {"diameter_mm": 2.5, "distance_from_molar_bracket_mm": 9.0},
    "mechanics": {"friction_coefficient": 0.2, "protraction_force_N": 1.5},
    "molar": {
        "cr_apical_mm": 6.5,
        "cr_lingual_mm": 4.8,
        "pdl": {"youngs_modulus_MPa": 0.2, "poisson_ratio": 0.4, "thickness_mm": 0.25},
    },
}


def _pdl_inverse_stiffness_by_hand() -> np.ndarray:
    """``K^-1`` about the CR (MODEL.md 3.5): film law by hand, ``K = sum w G^T D G`` per
    point with ``G = [I, -skew(r - c)]``, ``c`` the point through which a mesial force
    neither tips nor rotates the root (the default root: the case does not change it)."""
    e, nu, t = 0.2, 0.4, 0.25
    kn = e * (1 - nu) / ((1 + nu) * (1 - 2 * nu) * t)
    ks = e / (2 * (1 + nu) * t)
    quad = root_quadrature(root_geometry())

    def assemble(c: np.ndarray) -> np.ndarray:
        d = quad.points_mm - c
        n, w = quad.normals, quad.weights_mm2
        g = np.zeros((len(w), 3, 6))
        g[:, :, :3] = np.eye(3)
        zero = np.zeros(len(w))
        g[:, :, 3:] = np.stack(  # -skew(d): rows (0, dz, -dy), (-dz, 0, dx), (dy, -dx, 0)
            [
                np.stack([zero, d[:, 2], -d[:, 1]], -1),
                np.stack([-d[:, 2], zero, d[:, 0]], -1),
                np.stack([d[:, 1], -d[:, 0], zero], -1),
            ],
            1,
        )
        nn = n[:, :, None] * n[:, None, :]
        film = kn * nn + ks * (np.eye(3) - nn)
        return np.einsum("p,pki,pkl,plj->ij", w, g, film, g)

    c = np.linalg.inv(assemble(np.zeros(3)))
    # Mesial force on the line through (0, dy, dz): load (1, 0, 0, 0, dz, -dy); ry = rz = 0.
    a = np.array([[c[4, 4], -c[4, 5]], [c[5, 4], -c[5, 5]]])
    dz, dy = np.linalg.solve(a, -c[[4, 5], 0])
    return np.linalg.inv(assemble(np.array([0.0, dy, dz])))


def test_parameter_vector_matches_the_hand_construction():
    p = prm.PARAMS.unpack(prm.parameter_vector(Case.model_validate(CASE_FIELDS)))
    w, b = 0.018 * MM_PER_IN, 0.025 * MM_PER_IN  # wire height (z), width (y)
    e_mpa, nu = 200e3, 0.3
    g_mpa = e_mpa / (2 * (1 + nu))
    width = 3.5
    assert p.r_cr0_mm == pytest.approx([0.0, -4.8, -6.5], abs=1e-15)
    assert p.play_tip_rad == pytest.approx((0.022 - 0.018) * MM_PER_IN / width, rel=1e-12)
    assert p.play_rotation_rad == pytest.approx((0.028 - 0.025) * MM_PER_IN / width, rel=1e-12)
    assert p.eiy_Nmm2 == pytest.approx(e_mpa * b * w**3 / 12, rel=1e-12)
    assert p.eiz_Nmm2 == pytest.approx(e_mpa * w * b**3 / 12, rel=1e-12)
    assert p.gj_Nmm2 == pytest.approx(g_mpa * 0.181 * w * b**3, rel=1e-12)
    assert p.ea_N == pytest.approx(e_mpa * b * w, rel=1e-12)
    scalars = (p.clamp_x_mm, p.loop_x_mm, p.loop_diameter_mm, p.bracket_width_mm)
    assert scalars == pytest.approx((15.0, 9.0, 2.5, width), abs=1e-15)
    assert (p.friction_coefficient, p.protraction_force_N) == pytest.approx((0.2, 1.5))
    kinv = _pdl_inverse_stiffness_by_hand()
    got = np.asarray(p.kinv).reshape(6, 6)
    np.testing.assert_allclose(got, kinv, rtol=1e-8, atol=1e-10 * np.abs(kinv).max())
    assert (p.helix_offset_mm, p.bent_rest_shape, p.pdl_turns_with_tooth) == (0.0, 0.0, 0.0)
    assert np.all(np.asarray(p.anchorage_compliance) == 0.0)  # the fixed clamp
