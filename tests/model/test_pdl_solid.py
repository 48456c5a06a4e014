"""The PDL film law against a solid P2 tetrahedral FE of the layer (``tests/model/solid_pdl``).

First the solid FE itself: its element matrix against scikit-fem's own elasticity form, a
laterally confined slab against the closed form (uniform strain: exactly ``kn A`` and
``ks A``), a free-edged slab tilted in space whose normal stiffness falls short of ``kn A``
by an edge loss proportional to perimeter / area. Then the default root: each diagonal term
and the centre of resistance against ``solver.model.pdl``. Bounds are those measured
(``benchmarks/bench_pdl_solid.py`` prints the convergence table; docs/VALIDATION.md).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from skfem import Basis, ElementTetP2, ElementVector, MeshTet, asm
from skfem.models.elasticity import lame_parameters, linear_elasticity

from solver.model.inputs import root_geometry
from solver.model.pdl import (
    centre_of_resistance,
    film_stiffness_N_per_mm3,
    root_stiffness,
    stiffness_about,
)
from solver.model.root import root_surface_area_mm2
from solver.model.stiffness_check import check_user_stiffness
from tests.model import solid_pdl

E_MPA, NU, T_MM = 0.13, 0.45, 0.2
KN, KS = film_stiffness_N_per_mm3(E_MPA, NU, T_MM)


def test_element_matrix_matches_scikit_fem_vector_form() -> None:
    mesh = MeshTet.init_tensor(
        np.linspace(0, 1, 3), np.linspace(0, 1.3, 3), np.linspace(0, 0.7, 2)
    ).translated((0.3, -0.2, 0.1))
    scalar = Basis(mesh, ElementTetP2(), intorder=2)
    mine = solid_pdl.elasticity_matrix(scalar, E_MPA, NU).toarray()
    vector = Basis(mesh, ElementVector(ElementTetP2()))
    ref = asm(linear_elasticity(*lame_parameters(E_MPA, NU)), vector).toarray()
    perm = np.zeros(vector.N, dtype=int)
    for c in range(3):
        perm[3 * scalar.nodal_dofs[0] + c] = vector.nodal_dofs[c]
        perm[3 * scalar.edge_dofs[0] + c] = vector.edge_dofs[c]
    np.testing.assert_allclose(mine, ref[np.ix_(perm, perm)], rtol=0, atol=1e-12 * abs(ref).max())


@pytest.mark.parametrize(("direction", "film"), [(2, KN), (0, KS)])
def test_confined_slab_gives_the_film_law_exactly(direction: int, film: float) -> None:
    # Rollers on the sides make the exact solution the film law's uniform strain (linear in
    # z, so inside P2): the FE must give kn A (normal) and ks A (shear) to round-off.
    slab = solid_pdl.flat_surface(2.0, 1.5, 6, 5, T_MM)
    k = solid_pdl.confined_slab_stiffness_N_per_mm(slab, 2, E_MPA, NU, direction)
    assert k == pytest.approx(film * 3.0, rel=1e-9)


def _tilted_slab(length_mm: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Free-edged square slab turned in space; 3x3 translational stiffness, normal, tangent."""
    rot = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()
    flat = solid_pdl.flat_surface(length_mm, length_mm, n, n, T_MM)
    slab = solid_pdl.Surface(flat.points_mm @ rot.T, flat.triangles, flat.offsets_mm @ rot.T)
    centre = rot @ np.array([length_mm / 2, length_mm / 2, 0.0])
    k = solid_pdl.rigid_layer_stiffness(solid_pdl.extrude(slab, 2), E_MPA, NU, centre).stiffness
    return k[:3, :3], rot[:, 2], rot[:, 0]


def test_free_slab_edge_loss_scales_with_perimeter_over_area() -> None:
    # Measured (2 layers, h = 0.25 mm): normal -21.6 % at L = 2 mm, -11.5 % at L = 4 mm
    # (loss x L: 0.432 and 0.459 mm, ratio 0.94; an edge band of about 0.115 mm = 0.57 t
    # all round); shear -0.93 % and -0.46 %; shear-normal coupling 0.76 % and 0.40 % of ks A.
    loss_l = []
    for length, n in ((2.0, 8), (4.0, 16)):
        k, normal, tangent = _tilted_slab(length, n)
        area = length**2
        normal_rel = normal @ k @ normal / (KN * area) - 1.0
        shear_rel = tangent @ k @ tangent / (KS * area) - 1.0
        assert -0.25 < normal_rel < 0.0
        assert -0.01 < shear_rel < 0.0
        assert abs(tangent @ k @ normal) < 0.01 * KS * area
        loss_l.append(-normal_rel * length)
    assert loss_l[0] / loss_l[1] == pytest.approx(1.0, abs=0.07)
    assert 0.4 < loss_l[1] / 4 / T_MM < 0.8  # edge band in units of t


def test_default_root_solid_fe_against_the_film_law() -> None:
    root = root_geometry()
    surface = solid_pdl.root_surface(root, 1.0, T_MM)
    assert surface.area_mm2 == pytest.approx(root_surface_area_mm2(root), rel=0.01)
    result = solid_pdl.rigid_layer_stiffness(solid_pdl.extrude(surface, 1), E_MPA, NU)
    k_fe_local = check_user_stiffness(result.stiffness)
    k_film_local = root_stiffness(root, KN, KS)
    cr_film = centre_of_resistance(k_film_local, np.zeros(3))
    cr_fe = centre_of_resistance(k_fe_local, np.zeros(3))
    # Measured at this mesh (h = 1 mm, 1 layer, 24k dofs) against the film law, diagonal about
    # the film law's CR: +1.0 +5.1 +2.8 +3.7 +0.8 +4.7 %; CR 0.052 mm deeper. The finest
    # mesh of the benchmark (h = 0.25 mm, 2 layers, 577k dofs) gives +0.4 +3.4 -0.2 +2.1
    # +0.0 +3.3 % and 0.083 mm.
    rel = np.diag(stiffness_about(k_fe_local, np.zeros(3), cr_film)) / np.diag(
        stiffness_about(k_film_local, np.zeros(3), cr_film)
    )
    assert np.all(np.abs(rel - 1.0) < 0.06), rel
    assert abs(cr_fe[1]) < 1e-3  # buccolingual symmetry of the root
    assert -0.1 < cr_fe[2] - cr_film[2] < 0.0
