"""Case -> flat numeric parameter vector of the rollout (named entries, units, signs).

The forward rollout (``solver.forward.rollout``) is built once per step count with every case
quantity as a symbolic parameter; ``PARAMS`` below fixes the layout of that vector (the
table is generated from it). Frame and signs as MODEL.md 1 (x mesial, y buccal, z occlusal;
origin at the molar bracket slot centre before movement). The bends are a separate vector
``BENDS`` = (tip_back_rad, toe_in_rad) so that they can be differentiated on their own.
"""

from __future__ import annotations

import math

import numpy as np

from solver.model import anchorage
from solver.model.case import Case
from solver.model.inputs import molar_stiffness
from solver.model.layout import Entry, Layout, components
from solver.model.pdl import stiffness_about
from solver.model.stiffness_check import check_user_stiffness
from solver.model.wire import WireGeometry

PARAMS = Layout(
    "Rollout parameters",
    [
        Entry(
            "r_cr0_mm",
            3,
            "mm",
            "centre of resistance before movement (x, y, z)",
            components("r_cr0_{}_mm", "xyz"),
        ),
        Entry("clamp_x_mm", 1, "mm", "premolar clamp position C0 (interbracket distance)"),
        Entry("loop_x_mm", 1, "mm", "loop distance from the molar bracket a"),
        Entry("loop_diameter_mm", 1, "mm", "loop diameter D (0: plain wire)"),
        Entry("eiy_Nmm2", 1, "N mm^2", "in-plane bending rigidity E Iy"),
        Entry("eiz_Nmm2", 1, "N mm^2", "out-of-plane bending rigidity E Iz"),
        Entry("gj_Nmm2", 1, "N mm^2", "torsional rigidity G J"),
        Entry("ea_N", 1, "N", "axial rigidity E A"),
        Entry("bracket_width_mm", 1, "mm", "molar bracket width W"),
        Entry("friction_coefficient", 1, "-", "wire-slot friction coefficient mu"),
        Entry("protraction_force_N", 1, "N", "protraction force P"),
        Entry("play_tip_rad", 1, "rad", "slot play about y (tip)"),
        Entry("play_rotation_rad", 1, "rad", "slot play about z (rotation)"),
        Entry(
            "kinv",
            36,
            "mm/N, rad/(N mm)",
            "inverse PDL stiffness about the CR, 6x6 row-major, "
            "(Fx,Fy,Fz,Mx,My,Mz) -> (ux,uy,uz,rx,ry,rz)",
            components("kinv_{}{}", "012345", "012345"),
        ),
        Entry(
            "helix_offset_mm",
            1,
            "mm",
            "lingual offset of the mesial leg and clamp from the distal leg (0: planar turn)",
        ),
        Entry("bent_rest_shape", 1, "0/1", "1: wire flexibility on the bent centerline"),
        Entry(
            "pdl_turns_with_tooth", 1, "0/1", "1: PDL stiffness turned with the tooth's rotation"
        ),
        Entry(
            "anchorage_compliance",
            9,
            "mm/N, rad/(N mm)",
            "anchorage unit's sagittal inverse "
            "PDL stiffness (Fx, Fz, My) -> (ux, uz, ry) about the clamp, row-major (zero: the "
            "fixed clamp)",
            components("anchorage_compliance_{}{}", "xzr", "xzr"),
        ),
        Entry(
            "loop_inclination_rad",
            1,
            "rad",
            "loop plane turned about +x (negative: apex lingual); the kinks about its axes",
        ),
        Entry(
            "crown_inclination_rad",
            1,
            "rad",
            "molar long axis from the occlusal normal, buccolingual (negative: crown lingual)",
        ),
        Entry("crown_turns_slot", 1, "0/1", "1: the slot turned with the crown"),
        Entry("crown_sets_tooth_frame", 1, "0/1", "1: tooth-frame angles in the tooth's axes"),
    ],
)
"""Layout of the rollout parameter vector (one line per entry)."""

BENDS = Layout(
    "Bends",
    [
        Entry("tip_back_rad", 1, "rad", "tip-back bend (positive opposes mesial crown tip)"),
        Entry("toe_in_rad", 1, "rad", "toe-in bend (positive opposes mesial-in rotation)"),
    ],
)
"""Layout of the bend vector."""

__doc__ = BENDS.document(PARAMS.document(__doc__))

N_PARAMS = PARAMS.size
NAMES = PARAMS.names
"""One name per entry of the parameter vector, in order."""
N_BENDS = BENDS.size


def stiffness_about_cr(case: Case) -> np.ndarray:
    """6x6 tooth stiffness about the CR ``case.cr_position_mm()`` (N/mm, N, N mm/rad).

    The caller's ``molar.substructure_stiffness`` (given about the bracket slot centre,
    the origin) is moved to the CR; otherwise the patient's own root (``molar.anatomy``) or
    the default root, with the case's PDL.
    """
    r_cr = np.array(case.cr_position_mm(), dtype=float)
    user = case.molar.substructure_stiffness
    if user is not None:
        return stiffness_about(check_user_stiffness(user), np.zeros(3), r_cr)
    return molar_stiffness(case.molar)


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


def anchorage_compliance(case: Case) -> np.ndarray:
    """3x3 sagittal compliance of the anchorage unit about the clamp, (Fx, Fz, My) -> (ux, uz,
    ry) in mm/N, rad/(N mm); zeros for the fixed clamp."""
    unit = case.anchorage
    if unit.mode == "fixed":
        return np.zeros((3, 3))
    teeth = [
        anchorage.ToothRoot(
            t.name, t.root_surface_area_mm2, t.root_length_mm, t.crown_length_mm, t.crown_width_mm
        )
        for t in unit.teeth
    ]
    pdl = case.molar.pdl
    clamp = np.array([case.brackets.interbracket_distance_mm, -case.loop.helix_offset_mm, 0.0])
    k = anchorage.unit_stiffness(
        teeth, clamp, pdl.youngs_modulus_MPa, pdl.poisson_ratio, pdl.thickness_mm, unit.spread
    )
    return anchorage.sagittal_compliance(k)


def parameter_vector(case: Case) -> np.ndarray:
    """The case as the flat vector of ``PARAMS``, shape (PARAMS.size,).

    Raises ValueError when the tooth stiffness cannot be inverted.
    """
    section = case.section()
    return PARAMS.pack(
        r_cr0_mm=case.cr_position_mm(),
        clamp_x_mm=case.brackets.interbracket_distance_mm,
        loop_x_mm=case.loop.distance_from_molar_bracket_mm,
        loop_diameter_mm=case.loop.diameter_mm,
        eiy_Nmm2=section.eiy_Nmm2,
        eiz_Nmm2=section.eiz_Nmm2,
        gj_Nmm2=section.gj_Nmm2,
        ea_N=section.ea_N,
        bracket_width_mm=case.brackets.molar_bracket_width_mm,
        friction_coefficient=case.mechanics.friction_coefficient,
        protraction_force_N=case.mechanics.protraction_force_N,
        play_tip_rad=case.play_tip_rad(),
        play_rotation_rad=case.play_rotation_rad(),
        kinv=inverse_stiffness(case),
        helix_offset_mm=case.loop.helix_offset_mm,
        bent_rest_shape=float(case.mechanics.bent_rest_shape),
        pdl_turns_with_tooth=float(case.molar.pdl_turns_with_tooth),
        anchorage_compliance=anchorage_compliance(case),
        loop_inclination_rad=math.radians(case.loop.inclination_deg),
        crown_inclination_rad=math.radians(case.molar.crown_inclination_deg),
        crown_turns_slot=float(case.molar.crown_turns_slot),
        crown_sets_tooth_frame=float(case.molar.crown_sets_tooth_frame),
    )


def bend_vector(tip_back_deg: float = 0.0, toe_in_deg: float = 0.0) -> np.ndarray:
    """Bends ``(tip_back_rad, toe_in_rad)`` from degrees (positive opposes tip / rotation)."""
    return BENDS.pack(tip_back_rad=math.radians(tip_back_deg), toe_in_rad=math.radians(toe_in_deg))


def wire_geometry(p: object) -> WireGeometry:
    """The wire geometry held in a parameter vector (NumPy array or CasADi vector)."""
    v = PARAMS.unpack(p)
    return WireGeometry(
        v.clamp_x_mm, v.loop_x_mm, v.loop_diameter_mm, v.eiy_Nmm2, v.eiz_Nmm2, v.gj_Nmm2, v.ea_N
    )


def closure_limit_mm(p: object) -> object:
    """Largest bracket position ``a - D/2 - W/2`` (mm) before the bracket meets the loop."""
    v = PARAMS.unpack(p)
    return v.loop_x_mm - 0.5 * v.loop_diameter_mm - 0.5 * v.bracket_width_mm


def slot_roll_rad(p: object) -> object:
    """Turn of the molar's slot about +x (rad): minus the crown inclination when the slot
    follows the crown (a crown-lingual -20 deg turns the slot by +20 deg), else 0."""
    v = PARAMS.unpack(p)
    return -v.crown_turns_slot * v.crown_inclination_rad


def tooth_frame_rad(p: object) -> object:
    """Turn of the tooth's own axes about +x (rad) the tooth-frame angles are read in: minus
    the crown inclination when ``crown_sets_tooth_frame``, else 0 (the occlusal frame)."""
    v = PARAMS.unpack(p)
    return -v.crown_sets_tooth_frame * v.crown_inclination_rad


def as_dict(p: np.ndarray) -> dict[str, float]:
    """Named view of a parameter vector (for logs and error messages)."""
    return PARAMS.as_dict(p)
