"""PDL film law, 6x6 stiffness, rigid transforms, centre of resistance, caller's matrix."""

import math
import time

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from solver.model import inputs
from solver.model.case import Molar
from solver.model.inputs import default_root_summary, default_stiffness, root_geometry
from solver.model.pdl import (
    centre_of_resistance,
    film_stiffness_N_per_mm3,
    mesial_translational_stiffness_N_per_mm,
    rigid_displacement,
    rigid_map,
    root_stiffness,
    stiffness_about,
    surface_stiffness,
)
from solver.model.root import SurfaceQuadrature, root_quadrature
from solver.model.stiffness_check import check_user_stiffness

# Hand computation for E = 0.13 MPa, nu = 0.45, t = 0.2 mm:
#   kn = 0.13 * 0.55 / (1.45 * 0.10 * 0.2) = 0.0715 / 0.029 = 2.465517241...
#   ks = 0.13 / (2 * 1.45 * 0.2)           = 0.13 / 0.58   = 0.224137931...
KN = 0.0715 / 0.029
KS = 0.13 / 0.58
RNG = np.random.default_rng(20240607)


def _cylinder(radius: float, height: float, n_phi: int = 64, n_z: int = 8) -> SurfaceQuadrature:
    """Lateral surface of the cylinder x^2 + y^2 = R^2, 0 <= z <= H (built here, not in solver)."""
    phi = np.arange(n_phi) * 2 * np.pi / n_phi
    zg, wz = leggauss(n_z)
    z = 0.5 * height * (zg + 1)
    wz = 0.5 * height * wz
    ph, zz = np.meshgrid(phi, z, indexing="ij")
    normals = np.stack([np.cos(ph), np.sin(ph), np.zeros_like(ph)], -1).reshape(-1, 3)
    points = np.stack([radius * np.cos(ph), radius * np.sin(ph), zz], -1).reshape(-1, 3)
    weights = np.outer(np.full(n_phi, radius * 2 * np.pi / n_phi), wz).ravel()
    return SurfaceQuadrature(points, normals, weights)


def _sphere(radius: float, centre, n: int = 24) -> SurfaceQuadrature:
    """Sphere about ``centre``: Gauss-Legendre in cos(theta), trapezoid in phi."""
    mu, w_mu = leggauss(n)
    phi = np.arange(2 * n) * np.pi / n
    m, ph = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - m**2)
    normals = np.stack([s * np.cos(ph), s * np.sin(ph), m], -1).reshape(-1, 3)
    weights = np.outer(w_mu, np.full(2 * n, np.pi / n)).ravel() * radius**2
    return SurfaceQuadrature(np.asarray(centre) + radius * normals, normals, weights)


def _spd(n_extra: float = 1.0) -> np.ndarray:
    a = RNG.normal(size=(6, 6))
    return a @ a.T + n_extra * np.eye(6)


# ----------------------------------------------------------------------------- film law


def test_film_law_hand_computation():
    kn, ks = film_stiffness_N_per_mm3(0.13, 0.45, 0.2)
    assert kn == pytest.approx(2.4655172413793103, rel=1e-14)
    assert ks == pytest.approx(0.22413793103448276, rel=1e-14)
    assert (kn, ks) == pytest.approx((KN, KS), rel=1e-14)


def test_film_law_incompressible_free_case():
    # nu = 0: kn = E / t, ks = E / (2 t).
    assert film_stiffness_N_per_mm3(0.5, 0.0, 0.25) == pytest.approx((2.0, 1.0), rel=1e-14)


@pytest.mark.parametrize("args", [(0.13, 0.5, 0.2), (0.0, 0.45, 0.2), (0.13, 0.45, -0.1)])
def test_film_law_rejects_bad_parameters(args):
    with pytest.raises(ValueError):
        film_stiffness_N_per_mm3(*args)


# ----------------------------------------------------------------------------- closed-form shapes


def test_cylinder_against_analytic_integrals():
    r, h = 2.0, 7.0
    k = surface_stiffness(_cylinder(r, h), KN, KS, (0.0, 0.0, 0.0))
    s = KN + KS
    expected = {
        (0, 0): math.pi * r * h * s,
        (1, 1): math.pi * r * h * s,
        (2, 2): 2 * math.pi * r * h * KS,
        (3, 3): math.pi * r * (s * h**3 / 3 + KS * r**2 * h),
        (4, 4): math.pi * r * (s * h**3 / 3 + KS * r**2 * h),
        (5, 5): 2 * math.pi * r**3 * h * KS,
        (0, 4): math.pi * r * h**2 * s / 2,
        (1, 3): -math.pi * r * h**2 * s / 2,
    }
    for (i, j), value in expected.items():
        assert k[i, j] == pytest.approx(value, rel=1e-12), (i, j)
        assert k[j, i] == pytest.approx(value, rel=1e-12), (j, i)
    mask = np.ones((6, 6), bool)
    for i, j in expected:
        mask[i, j] = mask[j, i] = False
    np.testing.assert_allclose(k[mask], 0.0, atol=1e-10 * np.abs(k).max())
    # Lateral surface only: the CR for a force across the axis is at mid-height.
    np.testing.assert_allclose(centre_of_resistance(k, np.zeros(3)), [0, 0, h / 2], atol=1e-12)


def test_sphere_against_analytic_integrals_and_cr():
    radius, centre = 1.7, np.array([0.4, -2.0, -3.5])
    quad = _sphere(radius, centre)
    k = surface_stiffness(quad, KN, KS, centre)
    area = 4 * math.pi * radius**2
    tol = 1e-12 * k[3, 3]
    np.testing.assert_allclose(k[:3, :3], area * (KN + 2 * KS) / 3 * np.eye(3), atol=tol)
    np.testing.assert_allclose(k[3:, 3:], 2 / 3 * area * radius**2 * KS * np.eye(3), atol=tol)
    np.testing.assert_allclose(k[:3, 3:], 0.0, atol=1e-10 * k[0, 0])
    p = np.array([1.0, 2.0, 3.0])
    k_p = surface_stiffness(quad, KN, KS, p)
    np.testing.assert_allclose(
        centre_of_resistance(k_p, p), [p[0], centre[1], centre[2]], atol=1e-10
    )


# ----------------------------------------------------------------------------- rigid motion


def test_rigid_map_matches_cross_product():
    points = RNG.normal(size=(50, 3)) * 5
    p = RNG.normal(size=3)
    for _ in range(5):
        q = RNG.normal(size=6)
        direct = q[:3] + np.cross(q[3:], points - p)
        np.testing.assert_allclose(rigid_map(points, p) @ q, direct, atol=1e-12)
        np.testing.assert_allclose(rigid_displacement(q, points, p), direct, atol=1e-12)


def test_virtual_work_matches_film_energy():
    """q^T K q equals the film energy of the rigid displacement field, summed point by point."""
    quad = root_quadrature(root_geometry())
    p = np.array([0.3, -1.0, -4.0])
    k = surface_stiffness(quad, KN, KS, p)
    for _ in range(5):
        q = RNG.normal(size=6) * np.array([0.1, 0.1, 0.1, 0.01, 0.01, 0.01])
        u = q[:3] + np.cross(q[3:], quad.points_mm - p)
        un = np.einsum("ni,ni->n", u, quad.normals)
        energy = quad.weights_mm2 @ (KN * un**2 + KS * (np.einsum("ni,ni->n", u, u) - un**2))
        assert q @ k @ q == pytest.approx(energy, rel=1e-12)


def test_stiffness_about_matches_direct_assembly_and_round_trips():
    quad = root_quadrature(root_geometry())
    p, q = np.array([0.0, 0.0, 0.0]), np.array([1.0, -5.3, -7.3])
    k_p = surface_stiffness(quad, KN, KS, p)
    k_q = surface_stiffness(quad, KN, KS, q)
    np.testing.assert_allclose(stiffness_about(k_p, p, q), k_q, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(stiffness_about(k_q, q, p), k_p, rtol=1e-12, atol=1e-9)
    s = RNG.normal(size=3) * 4
    np.testing.assert_allclose(
        stiffness_about(stiffness_about(k_p, p, s), s, q), k_q, rtol=1e-12, atol=1e-9
    )


def test_stiffness_about_preserves_work():
    """Same physical motion, same energy, whichever reference point describes it."""
    k_p = _spd()
    p, q = RNG.normal(size=3), RNG.normal(size=3)
    k_q = stiffness_about(k_p, p, q)
    motion_q = RNG.normal(size=6)
    # A motion described about q, re-described about p: u_p = u_q + theta x (p - q).
    motion_p = np.concatenate([motion_q[:3] + np.cross(motion_q[3:], p - q), motion_q[3:]])
    assert motion_q @ k_q @ motion_q == pytest.approx(motion_p @ k_p @ motion_p, rel=1e-12)


# ----------------------------------------------------------------------------- default root


def test_default_stiffness_is_symmetric_positive_definite():
    k = default_stiffness()
    np.testing.assert_allclose(k, k.T, atol=1e-12 * np.abs(k).max())
    assert np.linalg.eigvalsh(k).min() > 0


def test_default_mesial_stiffness_in_model_range():
    k = default_stiffness()
    k00 = mesial_translational_stiffness_N_per_mm(k)
    assert 500.0 <= k00 <= 700.0
    # Independently of the G-matrix assembly: K00 = sum w (kn nx^2 + ks (1 - nx^2)).
    quad = root_quadrature(root_geometry())
    nx2 = quad.normals[:, 0] ** 2
    assert k00 == pytest.approx(quad.weights_mm2 @ (KN * nx2 + KS * (1 - nx2)), rel=1e-12)


OTHER_ROOT = {
    "mesiodistal_width_mm": 10.0,
    "buccolingual_width_mm": 9.5,
    "trunk_length_mm": 4.0,
    "root_length_mm": 14.0,
    "root_separation_mm": 5.5,
}


def _placed_root_stiffness_about_bracket(molar: Molar) -> np.ndarray:
    """The molar's root quadrature translated so that its CR (found here from the root-local
    assembly) lies on ``r_CR``, assembled directly about the bracket (origin): no
    ``stiffness_about``, no cached stiffness."""
    kn, ks = film_stiffness_N_per_mm3(
        molar.pdl.youngs_modulus_MPa, molar.pdl.poisson_ratio, molar.pdl.thickness_mm
    )
    quad = root_quadrature(root_geometry(molar.root))
    local_cr = centre_of_resistance(surface_stiffness(quad, kn, ks), np.zeros(3))
    r_cr = np.array([0.0, -molar.cr_lingual_mm, -molar.cr_apical_mm])
    placed = SurfaceQuadrature(quad.points_mm + (r_cr - local_cr), quad.normals, quad.weights_mm2)
    return surface_stiffness(placed, kn, ks, np.zeros(3))


@pytest.mark.parametrize(
    "apical, lingual, overrides",
    [
        (7.3, 5.3, {}),
        (6.0, 4.5, {"root": OTHER_ROOT}),
        (9.0, 0.0, {"pdl": {"youngs_modulus_MPa": 0.5, "poisson_ratio": 0.3}}),
    ],
)
def test_cr_recovered_from_matrix_about_bracket(apical, lingual, overrides):
    """Root geometry and film vary (what the stiffness depends on) as well as the CR offsets
    (where it applies): the default stiffness moved to the bracket equals the placed root
    assembled about the bracket directly, and its CR is ``r_CR``."""
    molar = Molar.model_validate(overrides).model_copy(  # lingual 0 lies outside the API's range
        update={"cr_apical_mm": apical, "cr_lingual_mm": lingual}
    )
    r_cr = np.array([0.0, -lingual, -apical])
    k_bracket = stiffness_about(default_stiffness(molar), r_cr, np.zeros(3))
    direct = _placed_root_stiffness_about_bracket(molar)
    np.testing.assert_allclose(k_bracket, direct, rtol=1e-9, atol=1e-9 * np.abs(direct).max())
    np.testing.assert_allclose(centre_of_resistance(direct, np.zeros(3)), r_cr, atol=1e-9)
    np.testing.assert_allclose(centre_of_resistance(k_bracket, np.zeros(3)), r_cr, atol=1e-9)


def test_force_through_cr_translates_and_force_at_bracket_tips_mesially():
    """Signs of MODEL.md section 1: a mesial pull at the bracket tips the crown mesially
    (rotation about y > 0) and rotates it mesial-in (rotation about z < 0)."""
    r_cr = np.array([0.0, -5.3, -7.3])
    k_bracket = stiffness_about(default_stiffness(), r_cr, np.zeros(3))
    force = 1.0
    # Mesial force whose line of action passes through the CR, as a load about the bracket.
    load_cr = np.concatenate([[force, 0, 0], np.cross(r_cr, [force, 0, 0])])
    q = np.linalg.solve(k_bracket, load_cr)
    assert abs(q[4]) < 1e-12 and abs(q[5]) < 1e-12 and q[0] > 0
    q = np.linalg.solve(k_bracket, [force, 0, 0, 0, 0, 0])
    assert q[4] > 0 and q[5] < 0


def test_default_converged_in_resolution():
    root = root_geometry()
    coarse = root_stiffness(root, KN, KS, 16)
    fine = root_stiffness(root, KN, KS, 48)
    np.testing.assert_allclose(coarse, fine, rtol=1e-7, atol=1e-7 * np.abs(fine).max())


def test_softer_pdl_scales_stiffness_linearly():
    k = default_stiffness()
    stiffer = Molar.model_validate({"pdl": {"youngs_modulus_MPa": 0.26}})
    thicker = Molar.model_validate({"pdl": {"thickness_mm": 0.4}})
    np.testing.assert_allclose(default_stiffness(stiffer), 2 * k, rtol=1e-12)
    np.testing.assert_allclose(default_stiffness(thicker), k / 2, rtol=1e-12)


def test_other_root_geometry_still_places_cr():
    """Another root: its stiffness about the CR equals the root assembled directly about its
    own CR (found by the definition: a mesial force through it does not tip or rotate), and
    that CR sits elsewhere on the root than the default root's."""
    pdl_props = {"youngs_modulus_MPa": 0.13, "poisson_ratio": 0.45, "thickness_mm": 0.2}
    molar = Molar.model_validate(
        {"pdl": pdl_props, "cr_apical_mm": 6.0, "cr_lingual_mm": 4.5, "root": OTHER_ROOT}
    )
    k = default_stiffness(molar)
    quad = root_quadrature(root_geometry(molar.root))
    local = np.linalg.inv(surface_stiffness(quad, KN, KS))
    # Mesial force through the root-local point (0, dy, dz): load (1, 0, 0, 0, dz, -dy);
    # zero rotation about y and z, solved here without centre_of_resistance.
    a = np.array([[local[4, 4], -local[4, 5]], [local[5, 4], -local[5, 5]]])
    dz, dy = np.linalg.solve(a, -local[[4, 5], 0])
    own_cr = np.array([0.0, dy, dz])
    direct = surface_stiffness(quad, KN, KS, own_cr)
    np.testing.assert_allclose(k, direct, rtol=1e-9, atol=1e-9 * np.abs(direct).max())
    c = np.linalg.inv(k)
    assert abs(c[4, 0]) <= 1e-9 * abs(c[0, 0]) and abs(c[5, 0]) <= 1e-9 * abs(c[0, 0])
    default_depth = default_root_summary().cr_depth_below_cervical_line_mm
    assert abs(-dz - default_depth) > 0.1  # the root matters: its CR is at another depth
    assert k[0, 0] > default_stiffness()[0, 0]  # bigger root, stiffer


def test_warm_default_stiffness_is_fast():
    default_stiffness()
    n = 200
    start = time.perf_counter()
    for _ in range(n):
        default_stiffness()
    assert (time.perf_counter() - start) / n < 1e-3


def test_summary_is_consistent():
    s = default_root_summary()
    assert s.centre_of_resistance_mm == pytest.approx((0.0, -5.3, -7.3))
    assert s.film_normal_stiffness_N_per_mm3 == pytest.approx(KN)
    assert s.mesial_translational_stiffness_N_per_mm == pytest.approx(default_stiffness()[0, 0])
    assert 0 < s.cr_depth_below_cervical_line_mm < root_geometry().root_length_mm
    assert s.cervical_line_centre_mm[2] == pytest.approx(-7.3 + s.cr_depth_below_cervical_line_mm)
    assert set(s.as_dict()) >= {"root_surface_area_mm2", "stiffness_diagonal"}


# ----------------------------------------------------------------------------- caller's matrix


def test_user_stiffness_accepted_unchanged():
    k = _spd()
    out = check_user_stiffness(k)
    np.testing.assert_array_equal(out, k)
    assert out is not k
    np.testing.assert_array_equal(check_user_stiffness(k.tolist()), k)


def test_user_stiffness_tiny_asymmetry_tolerated():
    k = _spd()
    k[0, 3] += 1e-8 * np.abs(k).max()
    np.testing.assert_array_equal(check_user_stiffness(k), k)


def test_user_stiffness_wrong_shape():
    with pytest.raises(ValueError, match=r"6x6.*shape \(5, 5\)"):
        check_user_stiffness(np.eye(5))
    with pytest.raises(ValueError, match="6x6"):
        check_user_stiffness([[1, 2], [3]])


def test_user_stiffness_not_finite():
    k = _spd()
    k[2, 4] = np.nan
    with pytest.raises(ValueError, match=r"K\[2\]\[4\] is not finite"):
        check_user_stiffness(k)
    k[2, 4] = np.inf
    with pytest.raises(ValueError, match="not finite"):
        check_user_stiffness(k)


def test_user_stiffness_not_symmetric():
    k = _spd()
    k[1, 5] += 1e-3 * np.abs(k).max()
    with pytest.raises(ValueError, match=r"not symmetric: K\[1\]\[5\]"):
        check_user_stiffness(k)


def test_user_stiffness_indefinite_reports_smallest_eigenvalue():
    k = np.diag([500.0, 300.0, 150.0, 5000.0, 8000.0, -2.5])
    with pytest.raises(ValueError, match=r"not positive definite: smallest eigenvalue -2\.5"):
        check_user_stiffness(k)
    with pytest.raises(ValueError, match="smallest eigenvalue 0"):
        check_user_stiffness(np.zeros((6, 6)))


def test_user_stiffness_complex_rejected():
    with pytest.raises(ValueError, match="real"):
        check_user_stiffness(np.eye(6) * (1 + 1j))


def test_the_cached_default_stiffness_is_a_fresh_copy_each_time():
    """A caller that writes into its matrix must not change the next caller's."""
    first = inputs.default_stiffness()
    expected = first.copy()
    first[0, 0] = -1.0
    assert np.array_equal(inputs.default_stiffness(), expected)
