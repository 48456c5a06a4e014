"""The forward run over the remodelling steps, bends as angles or as moment pairs."""

from __future__ import annotations

from app.schemas import BendMoments, SimulateRequest

STATE_KEYS = ("tip_deg", "rotation_deg", "mesial_mm", "extrusion_mm", "buccal_mm",
              "net_force_N", "friction_N")


def tooth_state(record: object) -> dict:
    """The ToothState fields of a solver state record (deg, mm, N)."""
    return {k: getattr(record, k) for k in STATE_KEYS}


def simulate_job(payload: dict) -> dict:
    """Worker job: a SimulateRequest as JSON in, the SimulateResponse as JSON out."""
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
        "final": tooth_state(run.final),
        "history": [{"step": row.step, **tooth_state(row)} for row in run.history],
        "bends": {"tip_back_deg": run.tip_back_deg, "toe_in_deg": run.toe_in_deg,
                  "m1_Nmm": run.m1_Nmm, "m2_Nmm": run.m2_Nmm},
        "steps_completed": run.steps_completed,
        "closed_space": run.closed_space,
        "closed_at_step": run.closed_at_step,
        "timing_ms": run.timing_ms,
    }
