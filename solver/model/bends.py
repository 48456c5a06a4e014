"""Tip-back and toe-in bends as kinks at the loop apex (MODEL.md 3.2).

The wire distal to the apex ``r_k = (a, 0, -D)`` is turned rigidly (small rotation) by

    beta = (0, -tip_back, +toe_in)   (rad, about x, y, z)

so tip-back rotates the distal leg about ``-y`` (distal crown tip direction, opposing
the mesial tip that is positive about ``y``) and toe-in about ``+z`` (opposing the
mesial-in rotation, reported as minus the rotation about ``z``).  At the bracket the
unloaded wire is then rotated by ``beta`` and displaced by ``beta x (r_b - r_k)``.

The paper makes the bends with equal and opposite moment pairs across one element of
length ``h``: ``m1 = beta_tb EIy / h`` (tip-back, in-plane) and ``m2 = beta_ti EIz / h``
(toe-in).  The paper's own angle/moment pairs do not share one ``h``: with the default
0.018 x 0.025 in steel section (EIy = 1011 N mm^2, EIz = 1951 N mm^2) they imply
h = 1.01 mm (200 N mm -> 11.5 deg), 5.6 mm (60 N mm -> 9.9 deg), 0.78 mm
(320 N mm -> 14.2 deg) and 12.7 mm (50 N mm -> 18.7 deg).  ``h`` is therefore a case
parameter (default 1.0 mm) and is not fitted to those pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi
from numbers import Real
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from solver.model.case import Case

_RAD_PER_DEG = pi / 180.0


@dataclass(frozen=True)
class BendAngles:
    """Bends as angles, deg (positive opposes mesial tip / mesial-in rotation)."""

    tip_back_deg: float
    toe_in_deg: float


@dataclass(frozen=True)
class BendPair(BendAngles):
    """Bends in both forms: angles (deg) and the paper's moment pairs m = beta E I / h (N mm)."""

    m1_Nmm: float
    m2_Nmm: float


def _numeric(*values: Any) -> bool:
    return all(isinstance(v, Real) for v in values)


def _pack(x: Any, y: Any, z: Any) -> Any:
    """NumPy (3,) array for numbers, a 3x1 CasADi expression otherwise."""
    if _numeric(x, y, z):
        return np.array([x, y, z], dtype=float)
    import casadi as ca

    return ca.vertcat(x, y, z)


def bend_rotation_rad(
    tip_back_rad: Any, toe_in_rad: Any, inclination_cos: Any = 1.0, inclination_sin: Any = 0.0
) -> Any:
    """Small rotation vector (rad) of the distal part: the kinks about the loop's own axes,
    ``beta = R_x(kappa) (0, -tip_back, +toe_in)``.

    The tip-back acts about the loop's normal ``(0, cos kappa, sin kappa)`` and the toe-in
    about its in-plane vertical ``(0, -sin kappa, cos kappa)``; ``kappa`` is the loop's
    inclination about ``+x`` (``loop.inclination_deg``; negative: apex lingual), given as its
    cosine and sine. ``kappa = 0``: ``(0, -tip_back, +toe_in)``. With ``kappa < 0`` a tip-back
    carries a toe-in component ``-sin(kappa) tip_back``.
    """
    by = inclination_cos * -tip_back_rad - inclination_sin * toe_in_rad
    bz = inclination_sin * -tip_back_rad + inclination_cos * toe_in_rad
    return _pack(0.0, by, bz)


def unloaded_offset_mm(
    xb_mm: Any,
    loop_x_mm: Any,
    loop_diameter_mm: Any,
    beta: Any,
    inclination_cos: Any = 1.0,
    inclination_sin: Any = 0.0,
) -> Any:
    """Displacement ``beta x (r_b - r_k)`` (mm) of the unloaded wire at the bracket.

    ``r_b = (xb, 0, 0)``, ``r_k = (a, D sin kappa, -D cos kappa)`` (the apex of the loop
    inclined by ``kappa`` about ``+x``); ``beta`` is any length-3 indexable (NumPy array,
    list, CasADi vector).  For ``xb < a`` a tip-back moves the wire at the bracket
    gingivally (``-z``) and a toe-in moves it lingually (``-y``).
    """
    dx = xb_mm - loop_x_mm
    dy = -loop_diameter_mm * inclination_sin
    dz = loop_diameter_mm * inclination_cos
    bx, by, bz = beta[0], beta[1], beta[2]
    return _pack(by * dz - bz * dy, bz * dx - bx * dz, bx * dy - by * dx)


def moments_from_angles(
    tip_back_deg: float,
    toe_in_deg: float,
    eiy_Nmm2: float,
    eiz_Nmm2: float,
    h_mm: float,
    h_toe_mm: float | None = None,
) -> tuple[float, float]:
    """Paper-style moment pair (N mm): ``m1 = beta_tb EIy / h``, ``m2 = beta_ti EIz / h_toe``.

    Angles in degrees, rigidities in N mm^2, element lengths in mm (``h_mm`` of the tip-back
    plane, ``h_toe_mm`` of the toe-in plane, default ``h_mm``); floats or CasADi symbols.
    """
    h_toe = h_mm if h_toe_mm is None else h_toe_mm
    return (
        tip_back_deg * _RAD_PER_DEG * eiy_Nmm2 / h_mm,
        toe_in_deg * _RAD_PER_DEG * eiz_Nmm2 / h_toe,
    )


def angles_from_moments(
    m1_Nmm: float,
    m2_Nmm: float,
    eiy_Nmm2: float,
    eiz_Nmm2: float,
    h_mm: float,
    h_toe_mm: float | None = None,
) -> tuple[float, float]:
    """Inverse of :func:`moments_from_angles`: (tip-back, toe-in) in degrees."""
    h_toe = h_mm if h_toe_mm is None else h_toe_mm
    return (
        m1_Nmm * h_mm / eiy_Nmm2 / _RAD_PER_DEG,
        m2_Nmm * h_toe / eiz_Nmm2 / _RAD_PER_DEG,
    )


def case_bend_pair(case: Case, tip_back_deg: float, toe_in_deg: float) -> BendPair:
    """Bends in degrees with their moment pairs (N mm, :func:`moments_from_angles`) on
    ``case``'s wire section and element lengths."""
    s, m = case.section(), case.mechanics
    m1, m2 = moments_from_angles(
        tip_back_deg, toe_in_deg, s.eiy_Nmm2, s.eiz_Nmm2, m.h_tip_mm(), m.h_toe_mm()
    )
    return BendPair(tip_back_deg, toe_in_deg, m1, m2)


def case_angles_deg(case: Case, m1_Nmm: float, m2_Nmm: float) -> tuple[float, float]:
    """:func:`angles_from_moments` on ``case``'s wire section and element lengths (deg)."""
    s, m = case.section(), case.mechanics
    return angles_from_moments(m1_Nmm, m2_Nmm, s.eiy_Nmm2, s.eiz_Nmm2, m.h_tip_mm(), m.h_toe_mm())
