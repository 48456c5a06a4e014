"""The inverse solve (IPOPT on the bends), verified by a forward run."""

from __future__ import annotations

from app.schemas import OptimiseRequest
from app.services.simulate import tooth_state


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
    r = inverse.optimise(req.case, options)
    return {
        "bends": {"tip_back_deg": r.tip_back_deg, "toe_in_deg": r.toe_in_deg,
                  "m1_Nmm": r.m1_Nmm, "m2_Nmm": r.m2_Nmm},
        "final": tooth_state(r.verified),
        "solver": {"status": r.status, "success": r.success, "iterations": r.iterations,
                   "wall_ms": r.wall_ms, "message": r.message, "active_bounds": r.active_bounds,
                   "ipopt_status": r.ipopt_status, "objective_value": r.objective_value},
        "beam_theory": {"tip_back_deg": r.beam_tip_back_deg, "toe_in_deg": r.beam_toe_in_deg},
    }
