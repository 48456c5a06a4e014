"""Case -> flat numeric parameter vector of the rollout (named indices, units, signs).

The forward rollout (``solver.rollout``) is built once per step count with every case
quantity as a symbolic parameter; this module fixes the layout of that vector. Frame and
signs as MODEL.md 1 (x mesial, y buccal, z occlusal; origin at the molar bracket slot
centre before movement). The bends are a separate two-vector ``(tip_back_rad, toe_in_rad)``
so that they can be differentiated on their own.

Layout (index: name, unit):

====  =====================  =========================================================
0-2   R_CR0                  centre of resistance before movement (x, y, z), mm
3     CLAMP_X                premolar clamp position C0 (interbracket distance), mm
4     LOOP_X                 loop distance from the molar bracket a, mm
5     LOOP_D                 loop diameter D, mm (0: plain wire)
6     EIY                    in-plane bending rigidity E Iy, N mm^2
7     EIZ                    out-of-plane bending rigidity E Iz, N mm^2
8     GJ                     torsional rigidity G J, N mm^2
9     EA                     axial rigidity E A, N
10    WIDTH                  molar bracket width W, mm
11    MU                     wire-slot friction coefficient, -
12    FORCE                  protraction force P, N
13    PLAY_Y                 slot play about y (tip), rad
14    PLAY_Z                 slot play about z (rotation), rad
15-50 KINV                   inverse PDL stiffness about the CR, 6x6 row-major,
                             (Fx,Fy,Fz,Mx,My,Mz) -> (ux,uy,uz,rx,ry,rz), mm/N, rad/(N mm)
====  =====================  =========================================================
"""

from __future__ import annotations

import math

import numpy as np

from solver.case import Case
from solver.pdl import check_user_stiffness, default_stiffness, stiffness_about
from solver.root import RootGeometry
from solver.wire import WireGeometry

R_CR0 = slice(0, 3)
CLAMP_X = 3
LOOP_X = 4
LOOP_D = 5
EIY = 6
EIZ = 7
GJ = 8
EA = 9
WIDTH = 10
MU = 11
FORCE = 12
PLAY_Y = 13
PLAY_Z = 14
KINV = slice(15, 51)
N_PARAMS = 51

SCALAR_NAMES = (
    "clamp_x_mm",
    "loop_x_mm",
    "loop_diameter_mm",
    "eiy_Nmm2",
    "eiz_Nmm2",
    "gj_Nmm2",
    "ea_N",
    "bracket_width_mm",
    "friction_coefficient",
    "protraction_force_N",
    "play_tip_rad",
    "play_rotation_rad",
)
NAMES = (
    ("r_cr0_x_mm", "r_cr0_y_mm", "r_cr0_z_mm")
    + SCALAR_NAMES
    + tuple(f"kinv_{i}{j}" for i in range(6) for j in range(6))
)
"""One name per entry of the parameter vector, in order."""

N_BENDS = 2
TIP_BACK = 0
TOE_IN = 1


def _root(case: Case) -> RootGeometry:
    """The case's root geometry, or the default root while the case has none."""
    root = getattr(case.molar, "root", None)
    if root is None:
        return RootGeometry()
    if isinstance(root, RootGeometry):
        return root
    return RootGeometry(**root.model_dump())


def stiffness_about_cr(case: Case) -> np.ndarray:
    """6x6 tooth stiffness about the CR ``case.cr_position_mm()`` (N/mm, N, N mm/rad).

    The caller's ``molar.substructure_stiffness`` (given about the bracket slot centre,
    the origin) is moved to the CR; otherwise the default root with the case's PDL.
    """
    r_cr = np.array(case.cr_position_mm(), dtype=float)
    user = case.molar.substructure_stiffness
    if user is not None:
        return stiffness_about(check_user_stiffness(user), np.zeros(3), r_cr)
    pdl = case.molar.pdl
    return default_stiffness(
        pdl.youngs_modulus_MPa,
        pdl.poisson_ratio,
        pdl.thickness_mm,
        case.molar.cr_apical_mm,
        case.molar.cr_lingual_mm,
        _root(case),
    )


MAX_CONDITION = 1e12
"""Largest accepted condition number of the tooth stiffness (beyond: treated as singular)."""


def inverse_stiffness(case: Case) -> np.ndarray:
    """``K^-1`` about the CR; ValueError when ``K`` is not finite or (numerically) singular."""
    k = stiffness_about_cr(case)
    if not np.all(np.isfinite(k)) or not np.linalg.cond(k) < MAX_CONDITION:
        raise ValueError(
            "the tooth stiffness is singular or not finite (a vanishing PDL modulus or an "
            "extreme root / substructure matrix): the step rule needs an invertible 6x6 K"
        )
    kinv = np.linalg.inv(k)
    if not np.all(np.isfinite(kinv)):
        raise ValueError("the inverse tooth stiffness is not finite")
    return kinv


def parameter_vector(case: Case) -> np.ndarray:
    """The case as the flat vector of the layout above, shape (N_PARAMS,).

    Raises ValueError when the tooth stiffness cannot be inverted.
    """
    section = case.section()
    p = np.empty(N_PARAMS)
    p[R_CR0] = case.cr_position_mm()
    p[CLAMP_X] = case.brackets.interbracket_distance_mm
    p[LOOP_X] = case.loop.distance_from_molar_bracket_mm
    p[LOOP_D] = case.loop.diameter_mm
    p[EIY] = section.eiy_Nmm2
    p[EIZ] = section.eiz_Nmm2
    p[GJ] = section.gj_Nmm2
    p[EA] = section.ea_N
    p[WIDTH] = case.brackets.molar_bracket_width_mm
    p[MU] = case.mechanics.friction_coefficient
    p[FORCE] = case.mechanics.protraction_force_N
    p[PLAY_Y] = case.play_tip_rad()
    p[PLAY_Z] = case.play_rotation_rad()
    p[KINV] = inverse_stiffness(case).ravel()
    return p


def bend_vector(tip_back_deg: float = 0.0, toe_in_deg: float = 0.0) -> np.ndarray:
    """Bends ``(tip_back_rad, toe_in_rad)`` from degrees (positive opposes tip / rotation)."""
    return np.array([math.radians(tip_back_deg), math.radians(toe_in_deg)])


def wire_geometry(p: object) -> WireGeometry:
    """The wire geometry held in a parameter vector (NumPy array or CasADi vector)."""
    return WireGeometry(p[CLAMP_X], p[LOOP_X], p[LOOP_D], p[EIY], p[EIZ], p[GJ], p[EA])


def closure_limit_mm(p: object) -> object:
    """Largest bracket position ``a - D/2 - W/2`` (mm) before the bracket meets the loop."""
    return p[LOOP_X] - 0.5 * p[LOOP_D] - 0.5 * p[WIDTH]


def as_dict(p: np.ndarray) -> dict[str, float]:
    """Named view of a parameter vector (for logs and error messages)."""
    return {name: float(v) for name, v in zip(NAMES, np.asarray(p, dtype=float), strict=True)}
