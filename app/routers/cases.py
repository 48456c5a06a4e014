"""GET /v1/cases/default: the paper's case with every default filled in."""

from __future__ import annotations

from fastapi import APIRouter

from solver.api import DEFAULT_CASE, Case

router = APIRouter(prefix="/v1", tags=["cases"])


@router.get(
    "/cases/default",
    response_model=Case,
    summary="The paper's case",
    description=(
        "The built-in default case (the paper's): 0.018 x 0.025 in stainless-steel wire, 3 mm "
        "loop 10.5 mm from the molar bracket, 16.1 mm to the premolar clamp, 4 mm bracket with "
        "a 0.022 x 0.028 in slot, P = 2 N, mu = 0.15, CR 7.3 mm apical and 5.3 mm lingual, "
        "1500 steps. Every field of every request defaults to this."
    ),
)
def get_default_case() -> Case:
    return DEFAULT_CASE
