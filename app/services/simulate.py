"""The forward run over the remodelling steps, bends as angles or as moment pairs."""

from __future__ import annotations

from app.schemas.bends import BendMoments, bends_note
from app.schemas.simulate import SimulateRequest, SimulateResponse
from app.services import caveats
from app.services.provenance import Stamped, stamp


def simulate_job(payload: dict) -> dict:
    """Worker job: a SimulateRequest as JSON in, the SimulateResponse as JSON out."""
    from solver.api import note_request, simulate

    req = SimulateRequest.model_validate(payload)
    note_request(req.case.steps)
    if isinstance(req.bends, BendMoments):
        run = simulate(
            req.case,
            history_every=req.history_every,
            m1_Nmm=req.bends.m1_Nmm,
            m2_Nmm=req.bends.m2_Nmm,
        )
    else:
        run = simulate(
            req.case, req.bends.tip_back_deg, req.bends.toe_in_deg, history_every=req.history_every
        )
    response = SimulateResponse.model_validate(Stamped(run, stamp(req.case)), from_attributes=True)
    response.bends.taken_as_zero = req.bends.taken_as_zero()
    note = bends_note(response.bends.taken_as_zero)
    if note:
        response.warnings.append(note)
    out = response.model_dump(mode="json")
    out["caveats"] = caveats.closure(run.warnings) + caveats.taken_as_zero(
        response.bends.taken_as_zero
    )
    return out
