"""Wire flexibility at the bracket: closed form against independent references."""

from __future__ import annotations

import itertools
from math import pi

import casadi as ca
import numpy as np
import pytest

from solver.model.section import Section
from solver.model.wire import (
    WireGeometry,
    flexibility_entries,
    flexibility_matrix,
    flexibility_quadrature,
    load_deflection_rate_N_per_mm,
    moment_to_force_ratio_mm,
    stiffness_transverse_rotational,
)
from tests.model.frame_fe import element_rotation, element_stiffness_local, frame_flexibility

# 0.018 x 0.025 in stainless steel, E = 200 GPa, nu = 0.3 (the paper's wire).
SECTION = Section.from_inches(0.018, 0.025, 200.0, 0.3)
BRACKETS_MM = (-1.0, 0.0, 2.3, 4.6, 8.0)
DIAMETERS_MM = (0.0, 2.0, 3.0, 4.0)
LOOP_X_MM = (8.0, 10.5)
CLAMP_X_MM = (12.0, 16.1)
# (i, j) pairs coupling the in-plane group (Fx, Fz, My) to the out-of-plane group
# (Fy, Mx, Mz): zero because the centerline lies in the xz plane.
IN_PLANE = (0, 2, 4)  # the rest, (1, 3, 5), is the out-of-plane group
SYMMETRY_ZEROS = [(i, j) for i in range(6) for j in range(6) if (i in IN_PLANE) != (j in IN_PLANE)]
SYMMETRY_ZEROS += [(3, 5), (5, 3)]  # Mx-Mz: odd about the loop's vertical axis


def geometry(clamp_x=16.1, loop_x=10.5, diameter=3.0, torsion="paper"):
    section = Section.from_inches(0.018, 0.025, 200.0, 0.3, torsion)
    return WireGeometry.from_section(section, clamp_x, loop_x, diameter)


def scale(c):
    d = np.sqrt(np.abs(np.diag(c)))
    return np.outer(d, d)


def test_from_section_copies_rigidities():
    g = WireGeometry.from_section(SECTION, 16.1, 10.5, 3.0)
    e = 200e3
    w, b = 0.018 * 25.4, 0.025 * 25.4
    assert g.eiy_Nmm2 == pytest.approx(e * b * w**3 / 12, rel=1e-12)
    assert g.eiz_Nmm2 == pytest.approx(e * w * b**3 / 12, rel=1e-12)
    assert g.gj_Nmm2 == pytest.approx(e / 2.6 * 0.181 * w * b**3, rel=1e-12)
    assert g.ea_N == pytest.approx(e * w * b, rel=1e-12)
    assert (g.clamp_x_mm, g.loop_x_mm, g.loop_diameter_mm) == (16.1, 10.5, 3.0)


@pytest.mark.parametrize("torsion", ["paper", "saint_venant"])
@pytest.mark.parametrize("diameter", DIAMETERS_MM)
@pytest.mark.parametrize("xb", BRACKETS_MM)
def test_rotational_diagonal_is_beam_theory(xb, diameter, torsion):
    """(a) MODEL.md 2 compliances: (C + pi D)/EIy and (C + pi D/2)/EIz + (pi D/2)/GJ."""
    g = geometry(diameter=diameter, torsion=torsion)
    c = flexibility_matrix(xb, g)
    span = 16.1 - xb
    assert c[4, 4] == pytest.approx((span + pi * diameter) / g.eiy_Nmm2, rel=1e-12)
    expected_rz = (span + pi * diameter / 2) / g.eiz_Nmm2 + (pi * diameter / 2) / g.gj_Nmm2
    assert c[5, 5] == pytest.approx(expected_rz, rel=1e-12)


def test_frame_element_has_rigid_body_modes():
    """The oracle's element: six rigid motions produce no nodal forces."""
    p1, p2 = np.array([1.0, 0.0, 0.3]), np.array([0.4, 0.0, -0.2])
    length, lam = element_rotation(p1, p2)
    t = np.kron(np.eye(4), lam)
    k = t.T @ element_stiffness_local(length, 5e4, 700.0, 1000.0, 1900.0) @ t
    for j in range(6):
        motion = np.zeros(6)
        motion[j] = 1.0
        u = np.concatenate([motion[:3], motion[3:]])
        rot = motion[3:]
        u2 = np.concatenate([motion[:3] + np.cross(rot, p2 - p1), rot])
        assert np.abs(k @ np.concatenate([u, u2])).max() < 1e-9 * np.abs(k).max()


def _compare_with_frame(xb, clamp_x, loop_x, diameter, n_loop_segments=128):
    g = geometry(clamp_x, loop_x, diameter)
    closed = flexibility_matrix(xb, g)
    fe = frame_flexibility(
        xb,
        clamp_x,
        loop_x,
        diameter,
        g.ea_N,
        g.gj_Nmm2,
        g.eiy_Nmm2,
        g.eiz_Nmm2,
        n_loop_segments=n_loop_segments,
    )
    return closed, fe


@pytest.mark.slow  # a random-case sweep
def test_closed_form_matches_frame_fe():
    """(b) every non-zero entry within 0.5 % of the frame FE; symmetry zeros are zero."""
    worst = 0.0
    for clamp_x, loop_x, diameter, xb in itertools.product(
        CLAMP_X_MM, LOOP_X_MM, DIAMETERS_MM, BRACKETS_MM
    ):
        closed, fe = _compare_with_frame(xb, clamp_x, loop_x, diameter)
        for i, j in SYMMETRY_ZEROS:
            assert closed[i, j] == 0.0
        zero = np.zeros((6, 6), dtype=bool)
        zero[tuple(np.array(SYMMETRY_ZEROS).T)] = True
        assert np.all(np.abs(fe[zero]) < 1e-7 * scale(fe)[zero])
        # With D = 0 the loop terms vanish as well (e.g. Fx-Fz); treat those as zeros.
        significant = ~zero & (np.abs(closed) > 1e-12 * scale(closed))
        assert np.all(np.abs(fe[~significant]) < 1e-7 * scale(fe)[~significant])
        rel = np.abs(fe - closed)[significant] / np.abs(closed)[significant]
        worst = max(worst, rel.max())
    assert worst < 5e-3
    assert worst > 0.0  # the FE is a genuinely different (polygonal) model


def test_frame_fe_difference_is_loop_discretisation():
    """Halving the polygon segments roughly quadruples the difference (second order)."""
    coarse = _compare_with_frame(2.3, 16.1, 10.5, 3.0, n_loop_segments=48)
    fine = _compare_with_frame(2.3, 16.1, 10.5, 3.0, n_loop_segments=96)
    err_coarse = np.abs(coarse[1] - coarse[0]).max() / np.abs(coarse[0]).max()
    err_fine = np.abs(fine[1] - fine[0]).max() / np.abs(fine[0]).max()
    assert 3.5 < err_coarse / err_fine < 4.5


@pytest.mark.parametrize("torsion", ["paper", "saint_venant"])
def test_closed_form_matches_quadrature(torsion):
    """(c) closed form vs Gauss-Legendre quadrature of B^T diag B, 1e-10 relative."""
    for clamp_x, loop_x, diameter, xb in itertools.product(
        CLAMP_X_MM, LOOP_X_MM, DIAMETERS_MM, BRACKETS_MM
    ):
        g = geometry(clamp_x, loop_x, diameter, torsion)
        closed = flexibility_matrix(xb, g)
        quad = flexibility_quadrature(xb, g)
        nonzero = closed != 0.0
        assert np.all(np.abs(quad - closed)[nonzero] <= 1e-10 * np.abs(closed)[nonzero])
        assert np.all(np.abs(quad[~nonzero]) < 1e-13 * scale(closed)[~nonzero])


@pytest.mark.parametrize("diameter", DIAMETERS_MM)
@pytest.mark.parametrize("xb", BRACKETS_MM)
def test_symmetric_positive_definite(xb, diameter):
    """(d)"""
    c = flexibility_matrix(xb, geometry(diameter=diameter))
    assert np.array_equal(c, c.T)
    assert np.linalg.eigvalsh(c).min() > 0.0
    np.linalg.cholesky(c)


def test_casadi_symbols_give_same_numbers():
    """(e) SX and MX symbols for the bracket position and every geometry field."""
    values = [
        3.7,
        16.1,
        10.5,
        3.0,
        SECTION.eiy_Nmm2,
        SECTION.eiz_Nmm2,
        SECTION.gj_Nmm2,
        SECTION.ea_N,
    ]
    expected = flexibility_matrix(values[0], WireGeometry(*values[1:]))
    for sym in (ca.SX, ca.MX):
        args = [sym.sym(name) for name in ("xb", "c0", "a", "d", "eiy", "eiz", "gj", "ea")]
        entries = flexibility_entries(args[0], WireGeometry(*args[1:]))
        f = ca.Function("cw", args, [ca.blockcat(entries)])
        got = np.array(f(*values))
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0.0)


def test_casadi_derivative_matches_finite_difference_of_quadrature():
    """d Cw / d xb through CasADi against central differences of the quadrature oracle."""
    g = geometry()
    xb = ca.SX.sym("xb")
    cw = ca.blockcat(flexibility_entries(xb, g))
    dcw = ca.Function("dcw", [xb], [ca.jacobian(ca.vec(cw), xb)])
    x0, h = 2.3, 1e-4
    fd = (flexibility_quadrature(x0 + h, g) - flexibility_quadrature(x0 - h, g)) / (2 * h)
    got = np.array(dcw(x0)).reshape(6, 6, order="F")
    np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())


@pytest.mark.parametrize("torsion", ["paper", "saint_venant"])
@pytest.mark.parametrize("xb", BRACKETS_MM)
def test_straight_wire_is_textbook_cantilever(xb, torsion):
    """(f) D = 0: cantilever of length L = C0 - xb pointing distally (-x) from the clamp.

    Tip load Fz: the tip slope along the beam is F L^2 / (2 EI) upwards going distally,
    i.e. duz/dx = -F L^2/(2 EIy); a rotation ry turns e_x into (1, 0, -ry), so
    ry = +L^2/(2 EIy).  Tip load Fy: duy/dx = rz, giving rz = -L^2/(2 EIz).
    """
    g = geometry(diameter=0.0, torsion=torsion)
    length = 16.1 - xb
    ea, gj, eiy, eiz = g.ea_N, g.gj_Nmm2, g.eiy_Nmm2, g.eiz_Nmm2
    expected = np.zeros((6, 6))
    expected[0, 0] = length / ea
    expected[1, 1] = length**3 / (3 * eiz)
    expected[2, 2] = length**3 / (3 * eiy)
    expected[3, 3] = length / gj
    expected[4, 4] = length / eiy
    expected[5, 5] = length / eiz
    expected[2, 4] = expected[4, 2] = length**2 / (2 * eiy)
    expected[1, 5] = expected[5, 1] = -(length**2) / (2 * eiz)
    c = flexibility_matrix(xb, g)
    np.testing.assert_allclose(c, expected, rtol=1e-12, atol=0.0)


def test_loop_adds_flexibility():
    """Every diagonal compliance grows with the loop diameter."""
    diags = [np.diag(flexibility_matrix(2.0, geometry(diameter=d))) for d in DIAMETERS_MM]
    assert np.all(np.diff(np.array(diags), axis=0) > 0.0)


def test_bad_geometry_rejected():
    with pytest.raises(ValueError):
        flexibility_matrix(11.0, geometry())  # bracket mesial of the loop
    with pytest.raises(ValueError):
        flexibility_quadrature(2.0, geometry(diameter=-1.0))


def test_held_block_stiffness_inverts_the_flexibility_block():
    c = flexibility_matrix(2.3, geometry())
    k = stiffness_transverse_rotational(c)
    assert k.shape == (5, 5)
    np.testing.assert_allclose(k @ c[1:, 1:], np.eye(5), atol=1e-9)
    # Held dofs at zero except uz = 1: the loads must reproduce uz = 1 through Cw.
    loads = np.concatenate([[0.0], k[:, 1]])
    np.testing.assert_allclose((c @ loads)[1:], [0, 1, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("xb", BRACKETS_MM)
def test_straight_wire_activation_is_guided_cantilever(xb):
    """D = 0: end displaced with its rotation held, F = 12 EI d / L^3, M = 6 EI d / L^2."""
    g = geometry(diameter=0.0)
    length = 16.1 - xb
    c = flexibility_matrix(xb, g)
    assert load_deflection_rate_N_per_mm(c) == pytest.approx(12 * g.eiy_Nmm2 / length**3)
    assert moment_to_force_ratio_mm(c) == pytest.approx(-length / 2)


def test_loop_lowers_load_deflection_rate():
    rates = [
        load_deflection_rate_N_per_mm(flexibility_matrix(2.0, geometry(diameter=d)))
        for d in DIAMETERS_MM
    ]
    assert np.all(np.diff(rates) < 0.0)
    assert moment_to_force_ratio_mm(flexibility_matrix(2.0, geometry())) < 0.0
