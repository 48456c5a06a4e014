"""CasADi rollout against the independent NumPy reference (quadrature compliance)."""

from __future__ import annotations

import numpy as np
import pytest

from solver.engine.jit import jit_available
from solver.forward import rollout as ro
from solver.forward.reference import simulate_reference
from solver.model import parameters as prm
from solver.model.case import Case
from tests.model.cases import random_case_fields

RTOL = 1e-8


def random_case(rng: np.random.Generator, steps: int) -> tuple[Case, np.ndarray]:
    case = Case.model_validate({**random_case_fields(rng), "steps": steps})
    bends = np.radians(rng.uniform(0.0, 20.0, size=2))
    return case, bends


def assert_agree(final_a, out_a, final_b, out_b):
    # Relative to each column's magnitude (some columns cross zero).
    scale_final = np.maximum(np.abs(final_b), np.abs(final_b).max() * 1e-3)
    assert np.all(np.abs(final_a - final_b) <= RTOL * scale_final)
    scale = np.abs(out_b).max(axis=0)
    scale[scale == 0.0] = 1.0
    assert np.all(np.abs(out_a - out_b) <= RTOL * scale[None, :])


CASES = [random_case(np.random.default_rng(seed), 200) for seed in range(12)]


@pytest.mark.slow  # a random-case sweep
@pytest.mark.parametrize("case, bends", CASES, ids=[f"seed{k}" for k in range(len(CASES))])
@pytest.mark.parametrize("compiled", [False, True], ids=["vm", "compiled"])
def test_rollout_matches_reference_on_random_cases(case, bends, compiled):
    if compiled and not jit_available():
        pytest.skip("no C compiler")
    p = prm.parameter_vector(case)
    final, out = ro.rollout_function(case.steps, compiled)(p, bends)
    final_ref, out_ref = simulate_reference(p, bends, case.steps)
    assert_agree(np.asarray(final).ravel(), np.asarray(out).T, final_ref, out_ref)


def test_rollout_matches_reference_default_case_1500_steps():
    case = Case()
    p = prm.parameter_vector(case)
    bends = prm.bend_vector(11.5, 9.9)
    final, out = ro.run(p, bends, 1500)
    final_ref, out_ref = simulate_reference(p, bends, 1500)
    assert_agree(final, out, final_ref, out_ref)


def test_rollout_matches_reference_through_space_closure():
    # Loop close to the bracket: limit a - D/2 - W/2 = 6 - 1 - 2 = 3 mm, reached in ~1100 steps.
    case = Case.model_validate(
        {"loop": {"distance_from_molar_bracket_mm": 6.0, "diameter_mm": 2.0}, "steps": 1500}
    )
    p = prm.parameter_vector(case)
    bends = np.zeros(2)
    final, out = ro.run(p, bends, 1500)
    final_ref, out_ref = simulate_reference(p, bends, 1500)
    assert out_ref[:, -1].max() == 1.0 and out_ref[0, -1] == 0.0
    assert np.array_equal(out[:, -1], out_ref[:, -1])
    assert_agree(final, out, final_ref, out_ref)


def test_reference_uses_the_quadrature_not_the_closed_form(monkeypatch):
    # The reference must be a second implementation: it calls flexibility_quadrature.
    import solver.forward.reference as ref

    calls = []
    original = ref.flexibility_quadrature

    def spy(xb, geom):
        calls.append(xb)
        return original(xb, geom)

    monkeypatch.setattr(ref, "flexibility_quadrature", spy)
    simulate_reference(prm.parameter_vector(Case()), np.zeros(2), 5)
    assert len(calls) == 5
