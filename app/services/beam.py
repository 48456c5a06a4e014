"""The paper's closed-form estimate (microseconds; runs inline or in a worker)."""

from __future__ import annotations

from app.schemas import BeamRequest, BeamResponse, SuggestedBends
from solver import beam


def beam_response(request: BeamRequest) -> BeamResponse:
    """Run the estimate (paper equations 2 to 5) and shape the answer."""
    est = beam.estimate(request.case, request.net_force_N)
    return BeamResponse(
        net_force_ratio=est.net_force_ratio,
        net_force_N=est.net_force_N,
        tip_deg=est.tip_deg,
        rotation_deg=est.rotation_deg,
        play_tip_deg=est.play_tip_deg,
        play_rotation_deg=est.play_rotation_deg,
        tip_with_play_deg=est.tip_with_play_deg,
        rotation_with_play_deg=est.rotation_with_play_deg,
        suggested_bends=SuggestedBends(
            tip_back_deg=est.suggested_tip_back_deg, toe_in_deg=est.suggested_toe_in_deg
        ),
    )


def beam_job(payload: dict) -> dict:
    """Worker job: a BeamRequest as JSON in, the BeamResponse as JSON out."""
    return beam_response(BeamRequest.model_validate(payload)).model_dump(mode="json")
