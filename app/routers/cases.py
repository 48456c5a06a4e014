"""GET /v1/cases/default: the paper's case with every default filled in; GET
/v1/cases/fe-fitted: the case fitted on the paper's three FE cases, with its provenance."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, Field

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


class NamedCase(BaseModel):
    """A named case and where its values come from."""

    name: str = Field(description="The case's name (the last part of its path).")
    description: str = Field(description="What the case is.")
    case: Case = Field(description="The case, every field filled in; usable as a request's case.")
    provenance: dict = Field(
        description="How it was made: the fitted values with standard errors and 95 % "
        "intervals, their correlation, the FE data fitted, forward runs at the FE's moment "
        "pairs and the optimal bends (objective 'final'), each beside the default case's."
    )


@router.get(
    "/cases/fe-fitted",
    response_model=NamedCase,
    summary="The case fitted on the paper's three FE cases",
    description=(
        "The paper's case with the per-plane bend element lengths and the loop's inclination "
        "(loop.inclination_deg) fitted by calibration to the paper's three FE cases driven by "
        "their moment pairs (0/0, 200/60, 320/50 N mm), with the fit's provenance and its "
        "optimal bends and moments beside the default case's. A fit, not a default: "
        "docs/VALIDATION.md gives its hold-out."
    ),
)
def get_fe_fitted_case() -> NamedCase:
    from solver.api import load_fitted_case

    return NamedCase.model_validate(load_fitted_case())
