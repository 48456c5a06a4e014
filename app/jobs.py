"""Solver work that runs inside worker processes: a JSON-able dict in, a dict out.

The HTTP layer validates the request, dumps it with ``model_dump(mode="json")`` and
hands it to a worker; the worker re-validates it (cheap) and calls the solver.
"""

from __future__ import annotations

from collections.abc import Callable

from app.schemas import (
    BeamRequest,
    BendMoments,
    LoopRequest,
    OptimiseRequest,
    SimulateRequest,
)


def beam_job(payload: dict) -> dict:
    """Beam-theory estimate (microseconds; also runnable inline)."""
    from app.routers.beam import beam_response

    return beam_response(BeamRequest.model_validate(payload)).model_dump(mode="json")


def _state(record: object) -> dict:
    keys = ("tip_deg", "rotation_deg", "mesial_mm", "extrusion_mm", "buccal_mm", "net_force_N",
            "friction_N")
    return {k: getattr(record, k) for k in keys}


def simulate_job(payload: dict) -> dict:
    """Forward run; bends as angles or moment pairs."""
    from solver import rollout
    from solver.simulate import simulate

    req = SimulateRequest.model_validate(payload)
    rollout.note_request(req.case.steps)
    if isinstance(req.bends, BendMoments):
        run = simulate(req.case, history_every=req.history_every,
                       tip_back_moment_Nmm=req.bends.m1_Nmm, toe_in_moment_Nmm=req.bends.m2_Nmm)
    else:
        run = simulate(req.case, req.bends.tip_back_deg, req.bends.toe_in_deg,
                       history_every=req.history_every)
    return {
        "final": _state(run.final),
        "history": [{"step": row.step, **_state(row)} for row in run.history],
        "bends": {"tip_back_deg": run.tip_back_deg, "toe_in_deg": run.toe_in_deg,
                  "m1_Nmm": run.m1_Nmm, "m2_Nmm": run.m2_Nmm},
        "steps_completed": run.steps_completed,
        "closed_space": run.closed_space,
        "closed_at_step": run.closed_at_step,
        "timing_ms": run.timing_ms,
    }


def loop_job(payload: dict) -> dict:
    """The wire's force system at one bracket position."""
    from solver.simulate import loop_force_system

    req = LoopRequest.model_validate(payload)
    fs = loop_force_system(req.case, req.bracket_position_mm)
    return {
        "bracket_position_mm": fs.bracket_position_mm,
        "flexibility_matrix": fs.flexibility_matrix,
        "stiffness_dofs": fs.stiffness_dofs,
        "stiffness_matrix": fs.stiffness_matrix,
        "load_deflection_rate_N_per_mm": fs.load_deflection_rate_N_per_mm,
        "moment_to_force_ratio_mm": fs.moment_to_force_ratio_mm,
    }


def optimise_job(payload: dict) -> dict:
    """Inverse solve, verified by a forward run."""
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
        "final": _state(r.verified),
        "solver": {"status": r.status, "success": r.success, "iterations": r.iterations,
                   "wall_ms": r.wall_ms, "message": r.message, "active_bounds": r.active_bounds,
                   "ipopt_status": r.ipopt_status, "objective_value": r.objective_value},
        "beam_theory": {"tip_back_deg": r.beam_tip_back_deg, "toe_in_deg": r.beam_toe_in_deg},
    }


def plot_job(payload: dict) -> dict:
    """Figure of a forward run (and of the unbent run), PNG or SVG, base64-encoded."""
    from app.routers.plot import plot_job as render

    return render(payload)


JOBS: dict[str, Callable[[dict], dict]] = {
    "beam": beam_job,
    "simulate": simulate_job,
    "loop": loop_job,
    "optimise": optimise_job,
    "plot": plot_job,
}


def run_job(name: str, payload: dict) -> dict:
    """Run job ``name`` on ``payload`` (called inside a worker process)."""
    return JOBS[name](payload)


def warm_up() -> None:
    """Build (and compile) the default solver functions once, at worker start."""
    from app.settings import get_settings
    from solver import inverse, simulate

    simulate.warm_up()
    inverse.warm_up(max_wall_s=get_settings().ipopt_max_wall_s)
