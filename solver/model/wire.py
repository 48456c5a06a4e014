"""Flexibility of the running-loop archwire at the molar bracket (MODEL.md 3.1).

Frame (MODEL.md 1): ``x`` mesial, ``y`` buccal, ``z`` occlusal, origin at the molar
bracket slot centre before movement.  The wire is clamped at the premolar bracket at
``x = C0``, runs straight distally to ``x = a``, makes one full circular turn of
diameter ``D`` in the ``xz`` plane (centre ``(a, 0, -D/2)``, apex ``(a, 0, -D)``) and
continues straight distally through the bracket point ``(xb, 0, 0)``, ``xb <= a``.

``Cw(xb)`` maps a load ``(Fx, Fy, Fz, Mx, My, Mz)`` applied to the wire at the bracket
point (N, N mm) to that point's ``(ux, uy, uz, rx, ry, rz)`` (mm, rad).  By
Castigliano, for the clamped (statically determinate) wire

    Cw = integral_clamp^xb B(s)^T diag(1/GJ, 1/EIy, 1/EIz, 1/EA) B(s) ds,

with the rows of ``B`` the twisting moment ``M.t``, the bending moments ``M.y`` and
``M.n`` (``n = t x y``) and the axial force ``F.t`` at arc length ``s`` for a unit load
at the bracket, ``M(s) = M + (r_b - r(s)) x F``.  Shear deformation and curved-beam
corrections are neglected (thin wire).

The dofs split into an in-plane group (``Fx, Fz, My``) and an out-of-plane group
(``Fy, Mx, Mz``); the centerline lies in the ``xz`` plane, so the cross terms vanish.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import pi
from numbers import Real
from typing import Any

import numpy as np

from solver.model.section import Section

DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")
LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
# Dofs the bracket holds (MODEL.md 3.3): transverse displacements and all rotations.
HELD_DOFS = (1, 2, 3, 4, 5)


@dataclass(frozen=True)
class WireGeometry:
    """Centerline geometry (mm) and section rigidities (N mm^2, N).

    Fields may be Python floats or CasADi SX/MX expressions.
    """

    clamp_x_mm: Any
    loop_x_mm: Any
    loop_diameter_mm: Any
    eiy_Nmm2: Any
    eiz_Nmm2: Any
    gj_Nmm2: Any
    ea_N: Any

    @classmethod
    def from_section(
        cls,
        section: Section,
        clamp_x_mm: Any,
        loop_x_mm: Any,
        loop_diameter_mm: Any,
    ) -> WireGeometry:
        """Geometry with the rigidities of ``section`` (wide side along ``y``)."""
        return cls(
            clamp_x_mm,
            loop_x_mm,
            loop_diameter_mm,
            section.eiy_Nmm2,
            section.eiz_Nmm2,
            section.gj_Nmm2,
            section.ea_N,
        )


def _check_numeric(xb_mm: Any, geom: WireGeometry) -> None:
    """Reject impossible numeric geometries; symbolic inputs pass unchecked."""
    values = (xb_mm, geom.clamp_x_mm, geom.loop_x_mm, geom.loop_diameter_mm)
    if not all(isinstance(v, Real) for v in values):
        return
    if not xb_mm <= geom.loop_x_mm < geom.clamp_x_mm:
        raise ValueError(
            f"need xb <= loop_x < clamp_x, got xb={xb_mm}, loop_x={geom.loop_x_mm}, "
            f"clamp_x={geom.clamp_x_mm}"
        )
    if geom.loop_diameter_mm < 0:
        raise ValueError(f"loop diameter must be >= 0, got {geom.loop_diameter_mm}")


def flexibility_entries(xb_mm: Any, geom: WireGeometry) -> list[list[Any]]:
    """Closed-form ``Cw(xb)`` as a 6x6 nested list (mm, rad per N, N mm).

    Uses only + - * / so that it works with floats and CasADi symbols alike.  With
    ``c = C0 - xb`` (straight length), ``e = a - xb`` (bracket-to-loop distance) and
    ``r = D/2``, the straight legs give the cantilever polynomials in ``c`` and the
    full circle adds its exact trigonometric moments (multiples of pi; all are
    polynomials in ``xb`` through ``e``).  Entries that vanish by symmetry are
    literal ``0.0``.
    """
    _check_numeric(xb_mm, geom)
    c = geom.clamp_x_mm - xb_mm
    e = geom.loop_x_mm - xb_mm
    r = 0.5 * geom.loop_diameter_mm
    fy = 1.0 / geom.eiy_Nmm2
    fz = 1.0 / geom.eiz_Nmm2
    ft = 1.0 / geom.gj_Nmm2
    fa = 1.0 / geom.ea_N
    pr = pi * r  # half the loop length
    ftz = ft + fz
    c2 = c * c
    r2 = r * r
    e2 = e * e

    # In-plane group (Fx, Fz, My): bending about y and axial force.
    cxx = (c + pr) * fa + 3.0 * pr * r2 * fy
    cxz = 2.0 * pr * r * e * fy
    cxmy = 2.0 * pr * r * fy
    czz = (c2 * c / 3.0 + pr * (2.0 * e2 + r2)) * fy + pr * fa
    czmy = (0.5 * c2 + 2.0 * pr * e) * fy
    cmymy = (c + 2.0 * pr) * fy
    # Out-of-plane group (Fy, Mx, Mz): bending about n and twist.
    cyy = c2 * c / 3.0 * fz + pr * ((3.0 * r2 + e2) * ft + (r2 + e2) * fz)
    cymx = -pr * r * ftz
    cymz = -0.5 * c2 * fz - pr * e * ftz
    cmxmx = c * ft + pr * ftz
    cmzmz = c * fz + pr * ftz

    z = 0.0
    return [
        [cxx, z, cxz, z, cxmy, z],
        [z, cyy, z, cymx, z, cymz],
        [cxz, z, czz, z, czmy, z],
        [z, cymx, z, cmxmx, z, z],
        [cxmy, z, czmy, z, cmymy, z],
        [z, cymz, z, z, z, cmzmz],
    ]


def flexibility_matrix(xb_mm: float, geom: WireGeometry) -> np.ndarray:
    """Closed-form ``Cw(xb)`` for numeric inputs, shape (6, 6)."""
    return np.array(flexibility_entries(xb_mm, geom), dtype=float)


@lru_cache(maxsize=32)
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _centerline_samples(
    xb_mm: float, geom: WireGeometry, n_leg: int, n_loop: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadrature points ``r`` (P, 3), unit tangents ``t`` (P, 3) and ``ds`` weights (P,)."""
    u, w = _gauss(n_leg)
    a, c0, radius = geom.loop_x_mm, geom.clamp_x_mm, 0.5 * geom.loop_diameter_mm
    x_legs = np.concatenate([xb_mm + (a - xb_mm) * u, a + (c0 - a) * u])
    w_legs = np.concatenate([(a - xb_mm) * w, (c0 - a) * w])
    r_legs = np.stack([x_legs, np.zeros_like(x_legs), np.zeros_like(x_legs)], axis=1)
    t_legs = np.tile([1.0, 0.0, 0.0], (x_legs.size, 1))
    if radius == 0.0:
        return r_legs, t_legs, w_legs
    v, wv = _gauss(n_loop)
    phi = 2.0 * pi * v
    s, co = np.sin(phi), np.cos(phi)
    zero = np.zeros_like(phi)
    r_loop = np.stack([a + radius * s, zero, radius * (co - 1.0)], axis=1)
    t_loop = np.stack([co, zero, -s], axis=1)
    w_loop = 2.0 * pi * radius * wv
    return (
        np.concatenate([r_legs, r_loop]),
        np.concatenate([t_legs, t_loop]),
        np.concatenate([w_legs, w_loop]),
    )


def flexibility_quadrature(
    xb_mm: float, geom: WireGeometry, n_loop: int = 16, n_leg: int = 3
) -> np.ndarray:
    """``Cw(xb)`` by Gauss-Legendre quadrature of ``B^T diag(...) B`` on the centerline.

    Independent of :func:`flexibility_entries`: the section loads are built from
    ``M(s) = M + (r_b - r(s)) x F`` for the six unit loads.  ``n_leg`` points per
    straight leg (integrand quadratic: exact for ``n_leg >= 2``), ``n_loop`` points on
    the circle (trigonometric integrand of degree 2: 5e-13 relative at 12, round-off at 14+).
    """
    _check_numeric(xb_mm, geom)
    r, t, ds = _centerline_samples(xb_mm, geom, n_leg, n_loop)
    ey = np.array([0.0, 1.0, 0.0])
    n = np.cross(t, ey)
    d = np.array([xb_mm, 0.0, 0.0]) - r  # (P, 3) lever from section to bracket
    eye = np.eye(3)
    # Internal force and moment for each unit load j: arrays (P, 6, 3).
    f_int = np.zeros((r.shape[0], 6, 3))
    f_int[:, :3, :] = eye
    m_int = np.zeros((r.shape[0], 6, 3))
    m_int[:, :3, :] = np.cross(d[:, None, :], eye[None, :, :])
    m_int[:, 3:, :] = eye
    b = np.stack(
        [
            np.einsum("pjk,pk->pj", m_int, t),
            m_int[:, :, 1],
            np.einsum("pjk,pk->pj", m_int, n),
            np.einsum("pjk,pk->pj", f_int, t),
        ],
        axis=1,
    )  # (P, 4, 6)
    compliance = np.array(
        [1.0 / geom.gj_Nmm2, 1.0 / geom.eiy_Nmm2, 1.0 / geom.eiz_Nmm2, 1.0 / geom.ea_N]
    )
    weighted = b * (ds[:, None] * compliance[None, :])[:, :, None]
    return np.einsum("pki,pkj->ij", weighted, b)


def stiffness_transverse_rotational(cw: np.ndarray) -> np.ndarray:
    """Stiffness of the dofs the bracket holds, (uy, uz, rx, ry, rz) -> (Fy, Fz, Mx, My, Mz).

    Inverse of the 5x5 block of ``Cw`` without the axial dof: the bracket slides along
    the wire, so ``ux`` is free and the axial load is a known (friction) force, here 0.
    Units: N/mm, N, N mm/rad (mixed blocks).
    """
    held = np.ix_(HELD_DOFS, HELD_DOFS)
    return np.linalg.inv(np.asarray(cw, dtype=float)[held])


def _vertical_activation(cw: np.ndarray) -> tuple[float, float]:
    """Loads (Fz, My) on the wire for uz = 1 mm with the other held dofs at 0."""
    k = stiffness_transverse_rotational(cw)
    iz, iry = HELD_DOFS.index(2), HELD_DOFS.index(4)
    return float(k[iz, iz]), float(k[iry, iz])


def load_deflection_rate_N_per_mm(cw: np.ndarray) -> float:
    """Vertical load-deflection rate of the wire at the bracket (N/mm).

    Activation: the bracket point is displaced occlusally (``uz``) with its rotations
    and its buccolingual position held and the wire free to slide (``Fx = 0``).  The
    value is the force ``Fz`` per mm (positive); the wire pushes back on the bracket
    with ``-Fz``.  A straight wire (``D = 0``) gives ``12 EIy / C^3``.
    """
    return _vertical_activation(cw)[0]


def moment_to_force_ratio_mm(cw: np.ndarray) -> float:
    """Moment-to-force ratio ``My / Fz`` (mm) of the vertical activation above.

    Signed in the frame of MODEL.md 1; the wire's loads on the bracket (``-Fz``,
    ``-My``) have the same ratio.  It is negative for this geometry: an occlusal
    activation makes the wire push the bracket gingivally and tip it mesially
    (``-My > 0``).  A straight wire gives ``-C/2``.
    """
    fz, my = _vertical_activation(cw)
    return my / fz
