"""Closed-form beam-theory estimate of the paper (equations 2 to 5).

The wire is a cantilever clamped at the premolar bracket. Under steady translation
the net force F = P / (1 + 2 mu (La + Ll) / W) acts at the centre of resistance; the
couples F La (tipping, about y) and F Ll (rotation, about z) load the wire:

    theta1 = F La (C + pi D) / (E Iy)
    theta2 = F Ll (C + pi D / 2) / (E Iz) + F Ll (pi D / 2) / (G J)

La = cr_apical_mm (7.3, the apical offset) drives tipping and Ll = cr_lingual_mm
(5.3, the lingual offset) drives rotation, as MODEL.md section 2 explains. Slot
play adds (slot_height - w) / W to the tip and (slot_depth - b) / W to the rotation.
Angles are positive for mesial crown tip and mesial-in rotation (MODEL.md section 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from solver.model.bends import BendAngles
from solver.model.case import Case


@dataclass(frozen=True)
class BeamEstimate:
    """Beam-theory estimate; forces in N, angles in degrees."""

    net_force_ratio: float
    net_force_N: float
    tip_deg: float
    rotation_deg: float
    play_tip_deg: float
    play_rotation_deg: float

    @property
    def tip_with_play_deg(self) -> float:
        return self.tip_deg + self.play_tip_deg

    @property
    def rotation_with_play_deg(self) -> float:
        return self.rotation_deg + self.play_rotation_deg

    @property
    def suggested_tip_back_deg(self) -> float:
        """Tip-back bend that cancels the predicted tip: the tip with play."""
        return self.tip_with_play_deg

    @property
    def suggested_toe_in_deg(self) -> float:
        """Toe-in bend that cancels the predicted rotation: the rotation with play."""
        return self.rotation_with_play_deg

    @property
    def suggested_bends(self) -> BendAngles:
        """The suggested tip-back and toe-in together, deg."""
        return BendAngles(self.suggested_tip_back_deg, self.suggested_toe_in_deg)


def net_force_ratio(
    friction_coefficient: float, arm_sum_mm: float, bracket_width_mm: float
) -> float:
    """Equation 2: F / P = 1 / (1 + 2 mu (La + Ll) / W)."""
    return 1.0 / (1.0 + 2.0 * friction_coefficient * arm_sum_mm / bracket_width_mm)


def tip_rad(
    net_force_N: float, arm_mm: float, span_mm: float, diameter_mm: float, eiy_Nmm2: float
) -> float:
    """Equation 3, first line: wire end rotation about y under the couple F La, rad."""
    return net_force_N * arm_mm * (span_mm + math.pi * diameter_mm) / eiy_Nmm2


def rotation_rad(
    net_force_N: float,
    arm_mm: float,
    span_mm: float,
    diameter_mm: float,
    eiz_Nmm2: float,
    gj_Nmm2: float,
) -> float:
    """Equation 3, second line: wire end rotation about z under the couple F Ll, rad."""
    half_loop_mm = math.pi * diameter_mm / 2.0
    bending = (span_mm + half_loop_mm) / eiz_Nmm2
    twisting = half_loop_mm / gj_Nmm2
    return net_force_N * arm_mm * (bending + twisting)


def estimate(case: Case, net_force_N: float | None = None) -> BeamEstimate:
    """Beam-theory estimate for ``case`` with C = brackets.interbracket_distance_mm.

    ``net_force_N`` fixes F instead of deriving it from P and friction (the paper's
    discussion quotes 8.7 / 3.4 deg for F = 1.0 N).
    """
    section = case.section()
    la_mm = case.molar.cr_apical_mm
    ll_mm = case.molar.cr_lingual_mm
    width_mm = case.brackets.molar_bracket_width_mm
    ratio = net_force_ratio(case.mechanics.friction_coefficient, la_mm + ll_mm, width_mm)
    force_N = ratio * case.mechanics.protraction_force_N if net_force_N is None else net_force_N
    span_mm = case.brackets.interbracket_distance_mm
    diameter_mm = case.loop.diameter_mm
    return BeamEstimate(
        net_force_ratio=ratio,
        net_force_N=force_N,
        tip_deg=math.degrees(tip_rad(force_N, la_mm, span_mm, diameter_mm, section.eiy_Nmm2)),
        rotation_deg=math.degrees(
            rotation_rad(force_N, ll_mm, span_mm, diameter_mm, section.eiz_Nmm2, section.gj_Nmm2)
        ),
        play_tip_deg=math.degrees(case.play_tip_rad()),
        play_rotation_deg=math.degrees(case.play_rotation_rad()),
    )
