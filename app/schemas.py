"""Request and response bodies shared by the routes (the Case itself lives in solver.case)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from solver.case import Case


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class CaseBody(_Body):
    """A body carrying a case; ``{}`` means the paper's case."""

    case: Case = Field(default_factory=Case, description="The protraction case; {} = the paper's.")


PAPER_CASE_EXAMPLES = {
    "paper_default": {
        "summary": "The paper's case (all defaults)",
        "value": {},
    },
    "paper_end_of_closure": {
        "summary": "The paper's beam-theory case: C = 11.5 mm at the end of closure",
        "value": {"case": {"brackets": {"interbracket_distance_mm": 11.5}}},
    },
}


class BeamRequest(CaseBody):
    """Beam-theory estimate request."""

    net_force_N: float | None = Field(
        None, gt=0, le=10,
        description="Fix the net force F (N) instead of deriving it from P and friction.",
        examples=[None],
    )


class SuggestedBends(BaseModel):
    """Beam-theory bends: the predicted tip and rotation with play, to be bent in reverse."""

    tip_back_deg: float = Field(description="Tip-back bend, deg (positive opposes mesial tip).")
    toe_in_deg: float = Field(description="Toe-in bend, deg (positive opposes mesial-in rotation).")


class BeamResponse(BaseModel):
    """Closed-form estimate (paper equations 2 to 5, moment arms as MODEL.md section 2)."""

    net_force_ratio: float = Field(description="F / P, net force over protraction force.")
    net_force_N: float = Field(description="Net force F acting at the centre of resistance, N.")
    tip_deg: float = Field(description="Wire-driven tip, deg, positive = mesial crown tip.")
    rotation_deg: float = Field(description="Wire-driven rotation, deg, positive = mesial-in.")
    play_tip_deg: float = Field(description="Slot play about y, (slot_height - w) / W, deg.")
    play_rotation_deg: float = Field(description="Slot play about z, (slot_depth - b) / W, deg.")
    tip_with_play_deg: float = Field(description="tip_deg + play_tip_deg.")
    rotation_with_play_deg: float = Field(description="rotation_deg + play_rotation_deg.")
    suggested_bends: SuggestedBends = Field(description="Bends that cancel tip and rotation.")


class Health(BaseModel):
    """Liveness answer."""

    status: str = Field(description="'ok' when the process is alive.")
    version: str = Field(description="Service version.")
