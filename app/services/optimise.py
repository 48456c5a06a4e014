"""The inverse solve (IPOPT on the bends), verified by a forward run."""

from __future__ import annotations

from app import budget
from app.schemas.optimise import OptimiseRequest, OptimiseResponse
from app.services import answer_checks, caveats
from app.services.provenance import Stamped, stamp


def optimise_job(payload: dict) -> dict:
    """Worker job: an OptimiseRequest as JSON in, the OptimiseResponse as JSON out."""
    from solver import api

    req = OptimiseRequest.model_validate(payload)
    answer_checks.check_request(req)
    api.note_request(req.case.steps)
    if req.objective == "robust":
        stamped = Stamped(_robust(req, budget.ipopt_max_wall_s()), stamp(req.case))
        out = OptimiseResponse.model_validate(stamped, from_attributes=True).model_dump(mode="json")
        out["caveats"] = caveats.closure(out["warnings"])
        return out
    guess = req.initial_guess
    options = api.InverseOptions(
        objective=req.objective,
        objective_frame=req.objective_frame,
        weight_tip=req.weights.tip,
        weight_rotation=req.weights.rotation,
        bounds=req.bounds,
        initial_guess_deg=None if guess is None else (guess.tip_back_deg, guess.toe_in_deg),
        max_wall_s=budget.ipopt_max_wall_s(),
    )
    result = api.optimise(req.case, options)
    stamped = Stamped(result, stamp(req.case))
    out = OptimiseResponse.model_validate(stamped, from_attributes=True).model_dump(mode="json")
    out.update(answer_checks.blocks(req, result))  # sensitivity / uncertainty, when asked
    out["caveats"] = caveats.closure(out["warnings"])
    return out


# --- objective "robust" (MODEL.md 5.4) ---
def _robust(req: OptimiseRequest, max_wall_s: float) -> object:
    """The robust solve over the request's scenarios (merged into its case); starts from the
    nominal answer, so ``initial_guess`` is not used."""
    from solver import api

    overrides = req.scenario_overrides()
    cases = [api.apply_override(req.case, o) for o in overrides]
    robust_options = api.RobustOptions(
        measure=req.robust_measure,
        weight_tip=req.weights.tip,
        weight_rotation=req.weights.rotation,
        bounds=req.bounds,
        max_wall_s=max_wall_s,
    )
    return api.optimise_robust(req.case, cases, robust_options, labels=overrides)
