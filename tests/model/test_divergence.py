"""Runs that oscillate instead of converging are rejected, by simulate and by the batch
alike; converging runs are far from the threshold. Reversals are counted here by a plain
loop over the NumPy reference implementation (``solver.forward.reference``), not by the code under
test."""

from __future__ import annotations

import numpy as np
import pytest

from solver.forward import batch, divergence
from solver.forward import rollout as ro
from solver.forward.reference import simulate_reference
from solver.forward.simulate import simulate
from solver.model import parameters as prm
from solver.model.case import Case


def _count_reversals(values: list[float]) -> int:
    count, before, last = 0, 0.0, 0.0
    for v in values:
        change = v - last
        floor = divergence.REVERSAL_FLOOR_DEG
        if change * before < 0 and abs(change) > floor and abs(before) > floor:
            count += 1
        before, last = change, v
    return count


def _reversals(case: Case, bends_deg: tuple[float, float], reference: bool) -> tuple[int, int]:
    run = simulate_reference if reference else ro.run
    _, out = run(prm.parameter_vector(case), np.radians(bends_deg), case.steps)
    done = case.steps - int(out[:, ro.OUTPUTS["closed"]].sum())
    counts = [_count_reversals(out[:, ro.OUTPUTS[q]].tolist()) for q in ("tip_deg", "rotation_deg")]
    return max(counts), done


def test_reversals_count_the_steps_that_change_direction():
    assert divergence.reversals([[1.0], [2.0], [1.0], [2.0], [3.0]]) == 2
    assert divergence.reversals([[0.0], [1e-9], [0.0]]) == 0  # below the floor
    assert divergence.reversals([[1.0, 0.0], [0.0, 1.0], [1.0, 2.0]]) == 2  # the larger


@pytest.mark.parametrize("bends_deg", [(0.0, 0.0), (11.5, 9.9)])
def test_an_oscillating_run_is_rejected_by_simulate_and_by_the_batch(bends_deg):
    case = Case.model_validate({"molar": {"pdl": {"youngs_modulus_MPa": 0.012}}})
    reversals, done = _reversals(case, bends_deg, reference=True)
    assert reversals > 0.5 * done  # the reference oscillates at most of its steps
    reversals, done = _reversals(case, bends_deg, reference=False)  # chaotic: other counts
    with pytest.raises(ValueError, match="oscillates") as info:
        simulate(case, *bends_deg, history_every=case.steps)
    assert f"{reversals} of its {done} steps" in str(info.value)
    rec = batch.final_records(
        prm.parameter_vector(case), np.radians(np.array(bends_deg))[:, None], case.steps
    )
    assert rec.error[0] == str(info.value) and np.isnan(rec.tip_deg[0])


@pytest.mark.parametrize("bends_deg", [(0.0, 0.0), (11.5, 9.9), (14.2, 18.7), (25.0, 0.0)])
def test_the_paper_case_is_far_from_the_oscillation_threshold(bends_deg):
    case = Case()
    reversals, done = _reversals(case, bends_deg, reference=True)
    assert reversals <= 0.1 * divergence.MAX_REVERSAL_FRACTION * done
    simulate(case, *bends_deg, history_every=case.steps)  # accepted
