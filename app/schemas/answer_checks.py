"""The sensitivity and uncertainty blocks of the /v1/optimise answer (MODEL.md 5.4)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.schemas.catalogue import ParameterRange


class BendDerivatives(BaseModel):
    """Derivatives of the recommended bends per unit of one parameter."""

    value: float = Field(description="The parameter's value in the case.")
    m1_Nmm: float = Field(description="d m1 / d parameter, N mm per unit.")
    m2_Nmm: float = Field(description="d m2 / d parameter, N mm per unit.")
    tip_back_deg: float = Field(description="d tip-back / d parameter, deg per unit.")
    toe_in_deg: float = Field(description="d toe-in / d parameter, deg per unit.")


class BendSensitivity(BaseModel):
    """d(m1, m2, tip-back, toe-in) / d(parameter) at the optimum (implicit-function rule)."""

    available: bool = Field(
        description="False when the solve did not converge to zero "
        "residuals (the rule needs them); parameters is then empty."
    )
    message: str = Field(description="How it was computed, or why not.")
    parameters: dict[str, BendDerivatives] = Field(description="Per catalogue parameter.")


class BendRange(BaseModel):
    recommended: float = Field(description="The recommended value.")
    low: float = Field(description="Lowest over the box (linearised).")
    high: float = Field(description="Highest over the box (linearised).")


class VerifiedPoint(BaseModel):
    parameters: dict[str, float] = Field(description="Parameter values of this point.")
    final_tip_deg: float | None = Field(description="Final tip with the recommended bends, deg.")
    final_rotation_deg: float | None = Field(
        description="Final rotation with the recommended bends, deg."
    )
    closed_space: bool | None = Field(description="True when the run closed the space.")
    error: str | None = Field(description="Why the run could not be made (else null).")


class BendUncertainty(BaseModel):
    """The recommended bends over a box of parameter values (MODEL.md 5.4)."""

    available: bool = Field(description="False when the sensitivity is not available.")
    message: str = Field(description="What was computed and how.")
    box: dict[str, ParameterRange] = Field(description="The box asked for.")
    tip_back_deg: BendRange | None
    toe_in_deg: BendRange | None
    m1_Nmm: BendRange | None
    m2_Nmm: BendRange | None
    sampling: Literal["corners", "halton"] | None = Field(
        description="'corners': every corner of the box (up to 3 parameters); 'halton': the "
        "first 64 points of the Halton sequence in the box (more parameters)."
    )
    points: list[VerifiedPoint] = Field(
        description="Forward runs of the recommended angles at each point."
    )
    largest_abs_tip_deg: float | None = Field(description="Largest |final tip| over the points.")
    largest_abs_rotation_deg: float | None = Field(
        description="Largest |final rotation| over the points."
    )
