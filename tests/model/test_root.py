"""Root geometry and surface quadrature, checked against independent integrals."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, special

from solver.model.inputs import root_geometry
from solver.model.root import (
    RootGeometry,
    elliptic_paraboloid_quadrature,
    furcation_roof_quadrature,
    root_quadrature,
    root_surface_area_mm2,
    trunk_lateral_quadrature,
)

ROOT = root_geometry()


def _dims(root: RootGeometry) -> tuple[float, float, float, float, float]:
    """Half separation c, root semi-axes a (x) and b (y), trunk and free root lengths."""
    c = root.root_separation_mm / 2
    a = (root.mesiodistal_width_mm - root.root_separation_mm) / 2
    b = root.buccolingual_width_mm / 2
    return c, a, b, root.trunk_length_mm, root.root_length_mm - root.trunk_length_mm


def _ellipse_perimeter(a: float, b: float) -> float:
    major, minor = max(a, b), min(a, b)
    return 4.0 * major * special.ellipe(1.0 - (minor / major) ** 2)


def _paraboloid_area_dblquad(a: float, b: float, length: float) -> float:
    """Area of z = L ((x/a)^2 + (y/b)^2) over the base ellipse, as a graph over (x, y)."""

    def integrand(y: float, x: float) -> float:
        return math.sqrt(1.0 + (2 * length * x / a**2) ** 2 + (2 * length * y / b**2) ** 2)

    area, _ = integrate.dblquad(
        integrand,
        -a,
        a,
        lambda x: -b * math.sqrt(max(0.0, 1 - (x / a) ** 2)),
        lambda x: b * math.sqrt(max(0.0, 1 - (x / a) ** 2)),
        epsabs=1e-10,
        epsrel=1e-10,
    )
    return area


@pytest.mark.parametrize("a, b, length", [(2.0, 4.25, 10.5), (3.0, 3.0, 5.0), (1.0, 2.5, 0.7)])
def test_paraboloid_area_matches_dblquad(a, b, length):
    quad = elliptic_paraboloid_quadrature(a, b, length, 1.3, -7.0, 24, 48)
    assert quad.area_mm2 == pytest.approx(_paraboloid_area_dblquad(a, b, length), rel=1e-7)


def test_paraboloid_of_revolution_area_closed_form():
    r, h = 3.0, 10.0
    exact = math.pi * r / (6 * h**2) * ((r**2 + 4 * h**2) ** 1.5 - r**3)
    quad = elliptic_paraboloid_quadrature(r, r, h, 0.0, 0.0, 24, 48)
    assert quad.area_mm2 == pytest.approx(exact, rel=1e-10)


def test_paraboloid_points_on_surface_and_normals_outward():
    a, b, length, cx, apex = 2.0, 4.0, 9.0, 2.5, -12.0
    quad = elliptic_paraboloid_quadrature(a, b, length, cx, apex, 12, 24)
    x, y, z = quad.points_mm.T
    level = (z - apex) / length - ((x - cx) / a) ** 2 - (y / b) ** 2
    np.testing.assert_allclose(level, 0.0, atol=1e-12)
    # Outward = along the gradient of f = (x-cx)^2/a^2 + y^2/b^2 - (z-apex)/L (f < 0 inside).
    grad = np.stack([2 * (x - cx) / a**2, 2 * y / b**2, -np.full_like(x, 1 / length)], axis=1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(quad.normals, grad, atol=1e-12)


def test_trunk_and_roof_areas_closed_form():
    c, a, b, trunk, _ = _dims(ROOT)
    lateral = trunk_lateral_quadrature(c, a, b, trunk, 16)
    perimeter = 4 * c + _ellipse_perimeter(a, b)
    assert lateral.area_mm2 == pytest.approx(perimeter * trunk, rel=1e-10)
    roof = furcation_roof_quadrature(c, a, b, -trunk, 16)
    assert roof.area_mm2 == pytest.approx(4 * c * b - math.pi * a * b, rel=1e-10)
    np.testing.assert_array_equal(roof.normals, np.tile([0.0, 0.0, -1.0], (len(roof.normals), 1)))
    np.testing.assert_array_equal(roof.points_mm[:, 2], -trunk)
    # Roof points lie inside the trunk hull and outside both root-base ellipses.
    x, y = roof.points_mm[:, 0], roof.points_mm[:, 1]
    assert np.all(np.abs(x) <= c) and np.all(np.abs(y) <= b)
    assert np.all(((np.abs(x) - c) / a) ** 2 + (y / b) ** 2 >= 1 - 1e-12)


def test_roof_when_roots_touch_has_no_inner_strip():
    c, a, b = 2.0, 2.0, 3.0
    roof = furcation_roof_quadrature(c, a, b, -1.0, 20)
    assert roof.area_mm2 == pytest.approx(4 * c * b - math.pi * a * b, rel=1e-10)


def test_total_root_area_matches_independent_sum():
    c, a, b, trunk, free = _dims(ROOT)
    expected = (
        (4 * c + _ellipse_perimeter(a, b)) * trunk
        + (4 * c * b - math.pi * a * b)
        + 2 * _paraboloid_area_dblquad(a, b, free)
    )
    assert root_surface_area_mm2(ROOT) == pytest.approx(expected, rel=1e-7)


@pytest.mark.parametrize(
    "root",
    [ROOT, RootGeometry(10.0, 9.0, 4.0, 14.0, 5.5), RootGeometry(8.0, 7.0, 2.0, 12.0, 4.0)],
)
def test_divergence_theorem_volume_and_orientation(root):
    """Closed by the cervical cap (normal +z, at z = 0): sum w n_i r_j = V delta_ij.

    Inward-pointing normals, wrong weights or gaps in the surface all break this.
    """
    c, a, b, trunk, free = _dims(root)
    cap_area = 4 * c * b + math.pi * a * b
    volume = cap_area * trunk + 2 * (0.5 * math.pi * a * b * free)
    quad = root_quadrature(root)
    moments = np.einsum("n,ni,nj->ij", quad.weights_mm2, quad.normals, quad.points_mm)
    np.testing.assert_allclose(moments, volume * np.eye(3), atol=1e-9 * volume)
    flux = quad.weights_mm2 @ quad.normals
    np.testing.assert_allclose(flux, [0.0, 0.0, -cap_area], atol=1e-9 * cap_area)


def test_refinement_converges():
    errors = []
    fine = root_quadrature(ROOT, 64)

    def moments(q):
        r, n, w = q.points_mm, q.normals, q.weights_mm2
        return np.array([w.sum(), w @ (r[:, 2] ** 2), w @ (n[:, 0] ** 2 * r[:, 2] ** 2)])

    reference = moments(fine)
    for res in (3, 6, 12, 24):
        errors.append(np.abs(moments(root_quadrature(ROOT, res)) / reference - 1).max())
    assert all(later < earlier for earlier, later in zip(errors, errors[1:], strict=False))
    assert errors[0] > 1e-4  # coarse really is coarse: the test can tell
    assert errors[-1] < 1e-10


def test_normals_are_unit_and_extent_matches_dimensions():
    quad = root_quadrature(ROOT)
    np.testing.assert_allclose(np.linalg.norm(quad.normals, axis=1), 1.0, atol=1e-13)
    x, y, z = quad.points_mm.T
    assert z.max() <= 1e-12 and z.min() >= -ROOT.root_length_mm - 1e-12
    assert z.min() < -ROOT.root_length_mm + 0.05
    assert np.abs(x).max() <= ROOT.mesiodistal_width_mm / 2 + 1e-12
    assert np.abs(y).max() <= ROOT.buccolingual_width_mm / 2 + 1e-12
    assert np.all(quad.weights_mm2 > 0)


def test_default_root_is_anatomically_sized():
    """Mandibular first molar: root ~13-14 mm, trunk ~3 mm, root surface ~400-450 mm^2."""
    assert 13.0 <= ROOT.root_length_mm <= 14.0
    assert 2.5 <= ROOT.trunk_length_mm <= 4.0
    assert 380.0 <= root_surface_area_mm2(ROOT) <= 460.0


def test_quadrature_is_cached_and_read_only():
    q1 = root_quadrature(ROOT)
    assert root_quadrature(root_geometry()) is q1
    with pytest.raises(ValueError):
        q1.weights_mm2[0] = 1.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"trunk_length_mm": -1.0}, "trunk_length_mm must be a positive"),
        ({"root_length_mm": float("nan")}, "root_length_mm must be a positive"),
        ({"trunk_length_mm": 14.0}, "must be shorter than root_length_mm"),
        ({"root_separation_mm": 9.5}, "must be smaller than mesiodistal_width_mm"),
        ({"root_separation_mm": 4.0}, "roots overlap"),
    ],
)
def test_invalid_geometry_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(ROOT, **kwargs)


def test_resolution_too_small_rejected():
    with pytest.raises(ValueError, match="resolution"):
        root_quadrature(ROOT, 1)
