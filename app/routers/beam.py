"""POST /v1/beam: the paper's closed-form estimate."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body

from app.errors import ERROR_RESPONSES
from app.schemas import PAPER_CASE_EXAMPLES, BeamRequest, BeamResponse, SuggestedBends
from solver import beam

router = APIRouter(prefix="/v1", tags=["beam theory"])


def beam_response(request: BeamRequest) -> BeamResponse:
    """Run the estimate and shape the answer (also used by the CLI)."""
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


@router.post(
    "/beam",
    response_model=BeamResponse,
    responses=ERROR_RESPONSES,
    summary="Beam-theory estimate of tip, rotation and suggested bends",
    description=(
        "Closed-form estimate of the paper (equations 2 to 5): net force ratio F/P, the tip "
        "and rotation the wire's elasticity allows under steady translation, the slot play, and "
        "the bends that cancel them. Uses `brackets.interbracket_distance_mm` as C (the paper "
        "quotes C = 11.5 mm, the span at the end of closure). Tipping is driven by the apical "
        "CR offset (7.3 mm), rotation by the lingual offset (5.3 mm). Positive tip = mesial "
        "crown tip; positive rotation = mesial-in."
    ),
)
def post_beam(
    request: Annotated[BeamRequest, Body(openapi_examples=PAPER_CASE_EXAMPLES)],
) -> BeamResponse:
    return beam_response(request)
