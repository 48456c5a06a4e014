"""The inverse solve (IPOPT on the bends), verified by a forward run."""

from __future__ import annotations

from app.schemas import OptimiseRequest, OptimiseResponse
from app.services.provenance import Stamped, stamp


def optimise_job(payload: dict) -> dict:
    """Worker job: an OptimiseRequest as JSON in, the OptimiseResponse as JSON out."""
    from app.settings import get_settings
    from solver import inverse, rollout

    req = OptimiseRequest.model_validate(payload)
    rollout.note_request(req.case.steps)
    guess = req.initial_guess
    options = inverse.Options(
        objective=req.objective,
        weight_tip=req.weights.tip,
        weight_rotation=req.weights.rotation,
        bounds=req.bounds,
        initial_guess_deg=None if guess is None else (guess.tip_back_deg, guess.toe_in_deg),
        max_wall_s=get_settings().ipopt_max_wall_s,
    )
    result = inverse.optimise(req.case, options)
    stamped = Stamped(result, stamp(req.case))
    return OptimiseResponse.model_validate(stamped, from_attributes=True).model_dump(mode="json")
