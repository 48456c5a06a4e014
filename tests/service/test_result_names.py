"""The solver's results carry the API's names: every field of each response is an
attribute of the solver's result of the same name (no mapping by hand), the scalar ones
with the same value; and the service's answer is that result, validated."""

from __future__ import annotations

import pytest
from pydantic import BaseModel

from app.schemas import BeamResponse, LoopResponse, OptimiseResponse, SimulateResponse
from app.services.beam import beam_job
from app.services.loop import loop_job
from app.services.optimise import optimise_job
from app.services.simulate import simulate_job
from solver.forward.simulate import loop_force_system, simulate
from solver.model import beam
from solver.model.case import Case
from solver.solves.inverse import Options, optimise

SHORT = Case.model_validate({"steps": 200})
STAMPED = {"model_version", "case_sha256"}
"""Fields the service adds to a result (its provenance), not the solver's."""
VOLATILE = {"timing_ms", "wall_ms"}


def _same_names(model: type[BaseModel], result: object, answer: dict, path: str = "") -> int:
    """Check every field of ``model`` against ``result``'s attribute and ``answer``'s
    entry; returns how many scalar values were compared."""
    compared = 0
    for name, field in model.model_fields.items():
        if name in STAMPED and not path:
            continue
        if not hasattr(result, name):  # only a field with a default may come from elsewhere
            assert not field.is_required(), f"the solver's result has no {path}{name}"
            continue
        value, said = getattr(result, name), answer[name]
        sub = field.annotation
        if isinstance(sub, type) and issubclass(sub, BaseModel) and value is not None:
            compared += _same_names(sub, value, said, f"{path}{name}.")
        elif isinstance(value, (int, float, str, bool)) and name not in VOLATILE:
            assert said == value, f"{path}{name}: answer {said!r}, solver {value!r}"
            compared += 1
    return compared


def test_beam_answer_is_the_estimate_by_name():
    result = beam.estimate(SHORT)
    assert _same_names(BeamResponse, result, beam_job({"case": SHORT.model_dump()})) >= 8


def test_simulate_answer_is_the_run_by_name():
    run = simulate(SHORT, 6.0, 4.0, history_every=50)
    answer = simulate_job(
        {
            "case": SHORT.model_dump(),
            "history_every": 50,
            "bends": {"tip_back_deg": 6.0, "toe_in_deg": 4.0},
        }
    )
    assert _same_names(SimulateResponse, run, answer) >= 10
    assert answer["bends"]["m1_Nmm"] == pytest.approx(run.m1_Nmm)
    assert answer["final"]["tip_deg"] == run.final.tip_deg


def test_loop_answer_is_the_force_system_by_name():
    result = loop_force_system(SHORT, 0.7)
    answer = loop_job({"case": SHORT.model_dump(), "bracket_position_mm": 0.7})
    assert _same_names(LoopResponse, result, answer) >= 3


def test_optimise_answer_is_the_result_by_name():
    r = optimise(SHORT, Options())
    answer = optimise_job({"case": SHORT.model_dump()})
    assert _same_names(OptimiseResponse, r, answer) >= 5
