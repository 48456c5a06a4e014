"""The solver's results carry the API's names: each response validates from its result
(simulate and optimise answers add the model version and the case's hash to it)."""

from __future__ import annotations

import pytest

from app.schemas import BeamResponse, LoopResponse, OptimiseResponse, SimulateResponse
from app.services.beam import beam_job
from app.services.loop import loop_job
from app.services.optimise import optimise_job
from app.services.provenance import Stamped, stamp
from app.services.simulate import simulate_job
from solver import beam
from solver.case import Case
from solver.inverse import Options, optimise
from solver.simulate import loop_force_system, simulate

SHORT = Case.model_validate({"steps": 200})


def _drop_timing(d: dict) -> dict:
    return {
        k: (_drop_timing(v) if isinstance(v, dict) else v)
        for k, v in d.items()
        if k not in ("timing_ms", "wall_ms")
    }


def test_beam_response_from_the_estimate():
    by_names = BeamResponse.model_validate(beam.estimate(SHORT), from_attributes=True)
    assert by_names.model_dump(mode="json") == beam_job({"case": SHORT.model_dump()})


def test_simulate_response_from_the_result():
    run = simulate(SHORT, 6.0, 4.0, history_every=50)
    stamped = Stamped(run, stamp(SHORT))
    by_names = SimulateResponse.model_validate(stamped, from_attributes=True).model_dump(
        mode="json"
    )
    by_job = simulate_job(
        {
            "case": SHORT.model_dump(),
            "history_every": 50,
            "bends": {"tip_back_deg": 6.0, "toe_in_deg": 4.0},
        }
    )
    assert _drop_timing(by_names) == _drop_timing(by_job)
    assert by_names["bends"]["m1_Nmm"] == pytest.approx(run.m1_Nmm)


def test_loop_response_from_the_force_system():
    by_names = LoopResponse.model_validate(loop_force_system(SHORT, 0.7), from_attributes=True)
    by_job = loop_job({"case": SHORT.model_dump(), "bracket_position_mm": 0.7})
    assert by_names.model_dump(mode="json") == by_job


def test_optimise_response_from_the_result():
    r = optimise(SHORT, Options())
    stamped = Stamped(r, stamp(SHORT))
    by_names = OptimiseResponse.model_validate(stamped, from_attributes=True).model_dump(
        mode="json"
    )
    by_job = optimise_job({"case": SHORT.model_dump()})
    assert _drop_timing(by_names) == _drop_timing(by_job)
