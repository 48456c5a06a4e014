"""POST /v1/beam: the paper's closed-form estimate."""

from __future__ import annotations

from fastapi import APIRouter

from app.errors import ERROR_RESPONSES
from app.kind_routes import post_kind
from app.services.beam import beam_response

router = APIRouter(prefix="/v1", tags=["beam theory"])

post_kind(
    router,
    "beam",
    "/beam",
    responses=ERROR_RESPONSES,
    answer=beam_response,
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
