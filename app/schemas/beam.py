"""POST /v1/beam: the paper's closed-form estimate (equations 2 to 5)."""

from __future__ import annotations

from pydantic import BaseModel, Field

from app.schemas.bends import SuggestedBends
from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field
from app.schemas.common import CaseBody


class BeamRequest(CaseBody):
    """Beam-theory estimate request."""

    net_force_N: float | None = Field(
        None,
        gt=0,
        le=10,
        description="Fix the net force F (N) instead of deriving it from P and friction.",
        examples=[None],
    )


class BeamResponse(BaseModel):
    """Closed-form estimate (paper equations 2 to 5; tip driven by the apical CR offset, rotation
    by the lingual one)."""

    model_config = ANSWER_CONFIG

    net_force_ratio: float = Field(description="F / P, net force over protraction force.")
    net_force_N: float = Field(description="Net force F acting at the centre of resistance, N.")
    tip_deg: float = Field(description="Wire-driven tip, deg, positive = mesial crown tip.")
    rotation_deg: float = Field(description="Wire-driven rotation, deg, positive = mesial-in.")
    play_tip_deg: float = Field(description="Slot play about y, (slot_height - w) / W, deg.")
    play_rotation_deg: float = Field(description="Slot play about z, (slot_depth - b) / W, deg.")
    tip_with_play_deg: float = Field(description="tip_deg + play_tip_deg.")
    rotation_with_play_deg: float = Field(description="rotation_deg + play_rotation_deg.")
    suggested_bends: SuggestedBends = Field(description="Bends that cancel tip and rotation.")
    caveats: list[Caveat] = caveats_field()
