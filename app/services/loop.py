"""The wire's force system at one bracket position."""

from __future__ import annotations

from app.schemas.loop import LoopRequest, LoopResponse
from app.services import caveats


def loop_job(payload: dict) -> dict:
    """Worker job: a LoopRequest as JSON in, the LoopResponse as JSON out."""
    from solver.api import loop_force_system

    req = LoopRequest.model_validate(payload)
    fs = loop_force_system(req.case, req.bracket_position_mm)
    out = LoopResponse.model_validate(fs, from_attributes=True).model_dump(mode="json")
    out["caveats"] = caveats.unused(caveats.LOOP_UNUSED)
    return out
