"""The paper's closed-form estimate (microseconds; runs inline or in a worker)."""

from __future__ import annotations

from app.schemas.beam import BeamRequest, BeamResponse
from app.schemas.caveats import Caveat
from app.services import caveats
from solver.api import beam_estimate


def beam_response(request: BeamRequest) -> BeamResponse:
    """Run the estimate (paper equations 2 to 5); the answer validates from its result."""
    est = beam_estimate(request.case, request.net_force_N)
    response = BeamResponse.model_validate(est, from_attributes=True)
    notes = caveats.unused(caveats.BEAM_UNUSED)
    if request.net_force_N is not None:
        notes += caveats.unused(
            {
                "case.mechanics.protraction_force_N": "net_force_N is given: "
                "case.mechanics.protraction_force_N (N) and the friction do not enter F"
            }
        )
    response.caveats = [Caveat.model_validate(c) for c in notes]
    return response


def beam_job(payload: dict) -> dict:
    """Worker job: a BeamRequest as JSON in, the BeamResponse as JSON out."""
    return beam_response(BeamRequest.model_validate(payload)).model_dump(mode="json")
