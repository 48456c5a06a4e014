"""The vectorised final records (solver.forward.batch) against single forward runs
(solver.forward.simulate)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from solver.forward import batch
from solver.forward import rollout as ro
from solver.forward.simulate import final_run, simulate
from solver.model import parameters as prm
from solver.model.case import Case
from solver.studies.bendmap import bend_map
from tests.model.cases import random_case_fields

TOL = 1e-9


def _check_against_simulate(
    case: Case, tb_deg: np.ndarray, ti_deg: np.ndarray, rec: batch.Records
) -> None:
    for k, (tb, ti) in enumerate(zip(tb_deg, ti_deg, strict=True)):
        run = simulate(case, float(tb), float(ti), history_every=case.steps)
        assert rec.error[k] is None
        for name in batch.FIELDS:
            assert abs(getattr(rec, name)[k] - getattr(run.final, name)) <= TOL, (k, name)
        assert rec.steps_completed[k] == run.steps_completed
        assert bool(rec.closed_space[k]) == run.closed_space


def test_every_point_of_the_default_map_equals_a_single_run():
    case = Case()
    result = bend_map(case, (0.0, 25.0, 1.0), (0.0, 25.0, 1.0))
    assert result.tip_deg.shape == (26, 26)
    for i, tb in enumerate(result.tip_back_deg):
        for j, ti in enumerate(result.toe_in_deg):
            run = simulate(case, float(tb), float(ti), history_every=case.steps)
            assert abs(result.tip_deg[i, j] - run.final.tip_deg) <= TOL
            assert abs(result.rotation_deg[i, j] - run.final.rotation_deg) <= TOL
            assert abs(result.mesial_mm[i, j] - run.final.mesial_mm) <= TOL
            assert abs(result.net_force_N[i, j] - run.final.net_force_N) <= TOL
            assert result.steps_completed[i, j] == run.steps_completed


def test_closed_space_points_report_the_last_completed_step():
    # a loop close to the bracket and a long run: every point closes, at different steps
    case = Case.model_validate({"steps": 3000, "loop": {"distance_from_molar_bracket_mm": 6.0}})
    tb = np.array([0.0, 5.0, 12.0, 15.0, 25.0])
    ti = np.array([0.0, 10.0, 3.0, 20.0, 0.0])
    rec = batch.final_records(
        prm.parameter_vector(case), np.radians(np.vstack([tb, ti])), case.steps, chunk=2
    )
    assert rec.closed_space.sum() >= 3
    assert len(set(rec.steps_completed.tolist())) > 1
    _check_against_simulate(case, tb, ti, rec)


def test_one_step_and_the_virtual_machine_agree_with_simulate():
    case = Case.model_validate({"steps": 1})
    tb, ti = np.array([0.0, 11.5]), np.array([0.0, 9.9])
    rec = batch.final_records(
        prm.parameter_vector(case), np.radians(np.vstack([tb, ti])), 1, compiled=False, threads=1
    )
    _check_against_simulate(case, tb, ti, rec)


def test_a_diverging_case_gets_the_verdict_simulate_gives():
    case = Case.model_validate({"molar": {"pdl": {"youngs_modulus_MPa": 0.01}}})
    rec = batch.final_records(prm.parameter_vector(case), np.radians([[0.0], [0.0]]), case.steps)
    with pytest.raises(ValueError) as info:
        simulate(case, history_every=case.steps)
    assert rec.error[0] == str(info.value)
    assert np.isnan(rec.tip_deg[0])


def test_overshoot_factors_equal_the_single_point_function():
    rng = np.random.default_rng(7)
    case = Case.model_validate({"molar": {"pdl": {"youngs_modulus_MPa": 0.02}}})
    p = prm.parameter_vector(case)
    bends = np.radians(rng.uniform(0.0, 20.0, (2, 6)))
    states = rng.normal(0.0, 0.05, (ro.N_STATE, 6))
    jac = (
        ro.step_jacobian_function()
        .map(6)(states, ro.derived_function().map(6)(np.repeat(p[:, None], 6, axis=1), bends))
        .full()
    )
    jacobians = jac.reshape(ro.N_STATE, 6, ro.N_STATE).transpose(1, 0, 2)
    expected = [ro.overshoot_factor(p, bends[:, k], states[:, k]) for k in range(6)]
    assert np.allclose(batch.overshoot_factors(jacobians), expected, rtol=1e-12, atol=0.0)
    assert max(expected) > 0.0


def test_progress_is_reported_per_chunk():
    seen = []
    batch.final_records(
        prm.parameter_vector(Case()),
        np.zeros((2, 5)),
        10,
        chunk=2,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert seen == [(2, 5), (4, 5), (5, 5)]


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match="bends_rad"):
        batch.final_records(prm.parameter_vector(Case()), np.zeros((3, 2)), 10)
    with pytest.raises(ValueError, match="params"):
        batch.final_records(np.zeros((5, 2)), np.zeros((2, 2)), 10)


@pytest.mark.parametrize("bent_rest_shape", [False, True])
def test_the_shared_constants_equal_the_derived_function_point_by_point(bent_rest_shape):
    case = Case.model_validate({"mechanics": {"bent_rest_shape": bent_rest_shape}})
    p = prm.parameter_vector(case)
    bends = np.radians(np.array([[0.0, 11.5, 14.2, 25.0, -3.0], [0.0, 9.9, 18.7, 0.0, 7.0]]))
    got = batch.constants(p, bends, threads=2)
    derived = ro.derived_function()
    for k in range(bends.shape[1]):
        assert np.array_equal(got[:, k], derived(p, bends[:, k]).full().ravel())


_VOLATILE = ("compiled", "rollout_ms", "timing_ms")


def _final_run_cases() -> list[tuple[Case, float, float]]:
    """Random cases with every mechanism drawn, a run whose space closes mid-way, one that
    closes before its first step and a diverging one."""
    rng = np.random.default_rng(31)
    out = []
    for _ in range(4):
        fields = random_case_fields(rng)
        fields["steps"] = int(rng.choice([200, 700]))
        fields["anchorage"] = {"mode": str(rng.choice(["fixed", "reciprocal"]))}
        fields["loop"]["helix_offset_mm"] = float(rng.uniform(0.0, 0.8))
        fields["mechanics"]["bent_rest_shape"] = bool(rng.random() < 0.5)
        fields["molar"] = {"pdl_turns_with_tooth": bool(rng.random() < 0.5)}
        out.append((Case.model_validate(fields), *rng.uniform(0.0, 20.0, 2)))
    closing = {"steps": 3000, "loop": {"distance_from_molar_bracket_mm": 6.0}}
    out.append((Case.model_validate(closing), 5.0, 10.0))
    at_once = {"loop": {"distance_from_molar_bracket_mm": 3.02, "diameter_mm": 2.0}, "steps": 50}
    out.append((Case.model_validate(at_once), 0.0, 0.0))
    return out


def test_the_verification_run_equals_simulate_field_by_field():
    """``simulate.final_run`` (the solves' verification run through the compiled record
    steps) against ``simulate(..., history_every=case.steps)``: every field but the timings
    the same, bit for bit, the closures included."""
    assert batch.warm_up(1, 1) is None and _record_library().wait(300)
    assert batch.library_ready()
    seen_closed = set()
    for case, tb, ti in _final_run_cases():
        params = prm.parameter_vector(case)
        got = final_run(case, float(tb), float(ti), params=params)
        want = simulate(case, float(tb), float(ti), history_every=case.steps)
        for f in dataclasses.fields(want):
            if f.name not in _VOLATILE:
                assert getattr(got, f.name) == getattr(want, f.name), (case, f.name)
        assert got.compiled
        seen_closed.add(want.steps_completed if want.closed_space else -1)
    assert 0 in seen_closed and len(seen_closed) >= 3  # open, closed mid-way, closed at once


def test_the_verification_run_takes_given_constants_and_rejects_a_diverging_case():
    assert _record_library().wait(300)
    case = Case.model_validate({"steps": 300, "mechanics": {"bent_rest_shape": True}})
    params = prm.parameter_vector(case)
    bends = prm.bend_vector(9.0, 4.0)
    q = ro.derived_function()(params, bends).full()
    given = final_run(case, 9.0, 4.0, params=params, constants=q)
    assert given.final == simulate(case, 9.0, 4.0, history_every=300).final
    other = ro.derived_function()(params, prm.bend_vector(0.0, 0.0)).full()
    wrong = final_run(case, 9.0, 4.0, params=params, constants=other)
    assert wrong.final == simulate(case, 0.0, 0.0, history_every=300).final  # the ones given
    soft = Case.model_validate({"molar": {"pdl": {"youngs_modulus_MPa": 0.01}}})
    with pytest.raises(ValueError) as info:
        simulate(soft, history_every=soft.steps)
    with pytest.raises(ValueError) as got:
        final_run(soft, 0.0, 0.0)
    assert str(got.value) == str(info.value)


def _record_library():
    from solver.engine.points import library

    return library(batch._record_step(), batch._record_final())
