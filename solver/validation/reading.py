"""The paper's angle reading: the relative angle of the loop's two legs (MODEL.md 5.2).

The FE made its bends by applying the moment pair ``m1`` (tip-back) and ``m2`` (toe-in) to
two adjacent wire nodes at the loop and reported "tip-back and toe-in angles" that grew from
11.5 / 9.9 deg (200 / 60 N mm) to 14.2 / 18.7 deg (320 / 50 N mm): the wire's measured
deformation, not a kink that ``m`` alone sets. This module computes the same reading in the
model: the moment pair (as the kink ``beta = m h / (E I)``, ``h`` the case's element length)
is applied to the assembled, unloaded wire (clamped at the premolar, engaged in the molar
bracket with its slot play, no protraction force, the molar at rest); the bracket's reaction
loads then bend the turn, and the reading is the rotation of the distal leg relative to the
mesial one across the turn:

    reading = beta + (Cw_loop @ L)[rotations]

with ``Cw_loop`` the turn's own share of the wire's flexibility (``solver.model.centerline``, the
case's helix offset and rest shape) and ``L`` the bracket's loads on the wire from the
contact law of ``solver.model.bracket`` at rest. Reported as tip-back = minus the rotation about
``y`` and toe-in = the rotation about ``z`` (degrees, positive as the bends). With the wire
out of the bracket the reading is the kink itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solver.model.bends import bend_rotation_rad, unloaded_offset_mm
from solver.model.bracket import plane_loads
from solver.model.case import Case
from solver.model.centerline import flexibility_matrix_general
from solver.model.plain import PlainDict


@dataclass(frozen=True)
class LegAngles(PlainDict):
    """Reading of the legs' relative angle for one moment pair (deg, N mm)."""

    m1_Nmm: float
    m2_Nmm: float
    kink_tip_back_deg: float
    """``m1 h / (E Iy)``: the reading with the wire out of the bracket."""
    kink_toe_in_deg: float
    """``m2 h / (E Iz)``."""
    tip_back_deg: float
    """Relative angle of the legs about ``-y`` with the wire engaged, deg."""
    toe_in_deg: float
    """Relative angle of the legs about ``z`` with the wire engaged, deg."""


def _h_mm(case: Case) -> tuple[float, float]:
    """Element lengths (tip-back plane, toe-in plane), mm (per-plane fields when present)."""
    mech = case.mechanics
    h = mech.bend_element_length_mm
    return (
        getattr(mech, "bend_element_length_tip_mm", None) or h,
        getattr(mech, "bend_element_length_toe_mm", None) or h,
    )


def leg_angles(case: Case, m1_Nmm: float, m2_Nmm: float) -> LegAngles:
    """The model's reading of the paper's bend angles for the moment pair ``(m1, m2)``."""
    section = case.section()
    h_tip, h_toe = _h_mm(case)
    tb = m1_Nmm * h_tip / section.eiy_Nmm2
    ti = m2_Nmm * h_toe / section.eiz_Nmm2
    beta = np.asarray(bend_rotation_rad(tb, ti), dtype=float)
    c0 = case.brackets.interbracket_distance_mm
    a, d = case.loop.distance_from_molar_bracket_mm, case.loop.diameter_mm
    offset = case.loop.helix_offset_mm
    shape_beta = tuple(beta) if case.mechanics.bent_rest_shape else (0.0, 0.0, 0.0)
    rigid = (section.eiy_Nmm2, section.eiz_Nmm2, section.gj_Nmm2, section.ea_N)
    cw = flexibility_matrix_general(0.0, c0, a, d, *rigid, offset, shape_beta)
    cw_loop = flexibility_matrix_general(0.0, c0, a, d, *rigid, offset, shape_beta, loop_only=True)
    w0 = np.asarray(unloaded_offset_mm(0.0, a, d, beta), dtype=float)
    f_z, m_y = plane_loads(
        -w0[2], -beta[1], case.play_tip_rad(), 0.0, cw[2, 2], cw[2, 4], cw[4, 4], cw[2, 0], cw[4, 0]
    )
    f_y, m_z = plane_loads(
        -w0[1],
        -beta[2],
        case.play_rotation_rad(),
        0.0,
        cw[1, 1],
        cw[1, 5],
        cw[5, 5],
        cw[1, 0],
        cw[5, 0],
    )
    loads = np.array([0.0, float(f_y), float(f_z), 0.0, float(m_y), float(m_z)])
    relative = beta + cw_loop[3:6] @ loads
    return LegAngles(
        m1_Nmm=float(m1_Nmm),
        m2_Nmm=float(m2_Nmm),
        kink_tip_back_deg=math.degrees(tb),
        kink_toe_in_deg=math.degrees(ti),
        tip_back_deg=-math.degrees(relative[1]),
        toe_in_deg=math.degrees(relative[2]),
    )
