"""The wire's force system at one bracket position."""

from __future__ import annotations

from app.schemas import LoopRequest


def loop_job(payload: dict) -> dict:
    """Worker job: a LoopRequest as JSON in, the LoopResponse as JSON out."""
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
