"""What every body shares: the strict base, the body carrying a case, IPOPT's report."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from solver.api import Case


class StrictBody(BaseModel):
    """A request body: unknown keys, NaN and infinity, and coercion between types are
    rejected (422 naming the field)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class CaseBody(StrictBody):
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


WARNINGS_DESCRIPTION = (
    "What to know before acting on this answer: the space closed before the last step, a "
    "bend member taken as 0. Empty when nothing was assumed."
)


# The provenance fields of a simulate or optimise answer.
MODEL_VERSION_DESCRIPTION = (
    "Package version + short fingerprint of the model "
    "(solver source, defaults, numerical libraries) that answered."
)
CASE_SHA256_DESCRIPTION = "SHA-256 of the case as canonical JSON, defaults filled in."


TRAVEL_DESCRIPTION = (
    "Mesial travel the case allows before the molar bracket meets the loop, a - D/2 - W/2, "
    "mm (a = loop.distance_from_molar_bracket_mm, centre to centre)."
)


class SolverReport(BaseModel):
    """What IPOPT did."""

    status: Literal["converged", "bound_limited", "max_iterations", "time_limit", "failed"]
    success: bool = Field(description="True only for 'converged'.")
    iterations: int = Field(
        description="IPOPT iterations in all (for the inverse solve, its first, unbounded attempt"
        " included)."
    )
    wall_ms: float = Field(description="IPOPT wall time, ms.")
    message: str = Field(description="What the status means for these bends.")
    active_bounds: list[str] = Field(description="Bounds that hold the answer back.")
    ipopt_status: str = Field(description="IPOPT's own return status.")
    objective_value: float = Field(description="Final objective, deg^2.")
