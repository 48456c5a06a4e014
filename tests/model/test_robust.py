"""Robust bends over the friction scenarios (MODEL.md 5.4), checked with forward runs only."""

from __future__ import annotations

import numpy as np
import pytest

from solver.engine import jit
from solver.forward import batch
from solver.forward import rollout as ro
from solver.forward.reference import simulate_reference
from solver.forward.simulate import simulate
from solver.model import parameters as prm
from solver.model.case import Case
from solver.solves import robust

BASE = Case()
SLOW_OK = 120.0
"""IPOPT wall limit for the tests: a loaded machine must not turn a solve into a failure."""


@pytest.fixture(scope="module")
def scenarios() -> list[Case]:
    return [robust.scenario_case(BASE, o) for o in robust.default_scenarios()]


def _residuals(scenarios: list[Case], bends_deg: np.ndarray) -> np.ndarray:
    """(points, scenarios, 2) final tip and rotation (deg) by forward runs at each bend pair."""
    bends_deg = np.atleast_2d(bends_deg)
    n, s = bends_deg.shape[0], len(scenarios)
    params = np.column_stack([prm.parameter_vector(c) for c in scenarios])
    p = np.tile(params, (1, n))
    b = np.radians(np.repeat(bends_deg, s, axis=0).T)
    rec = batch.final_records(p, b, BASE.steps)
    return np.stack([rec.tip_deg, rec.rotation_deg], axis=1).reshape(n, s, 2)


@pytest.fixture(scope="module")
def worst(scenarios: list[Case]) -> robust.Result:
    return robust.optimise(BASE, scenarios, robust.Options(measure="worst", max_wall_s=SLOW_OK))


def test_scenarios_merge_into_the_base_case():
    c = robust.scenario_case(
        Case.model_validate({"mechanics": {"protraction_force_N": 1.5}}),
        {"mechanics": {"friction_coefficient": 0.3}},
    )
    assert c.mechanics.friction_coefficient == 0.3
    assert c.mechanics.protraction_force_N == 1.5


def test_worst_case_is_no_worse_than_the_nominal_answer(worst: robust.Result):
    assert worst.success, worst.message
    report = worst.robust
    assert report.worst_robust.abs_max_deg <= report.worst_nominal.abs_max_deg + 1e-9
    # the paper's friction range matters: the nominal bends are clearly beaten
    assert report.worst_robust.abs_max_deg < report.worst_nominal.abs_max_deg - 0.1
    # the base case (friction 0.15) at the robust bends, through the NumPy reference (a
    # second implementation of the rollout, not the one the solve used)
    bends = prm.bend_vector(worst.tip_back_deg, worst.toe_in_deg)
    _, out = simulate_reference(prm.parameter_vector(BASE), bends, BASE.steps)
    for name in ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N"):
        assert getattr(worst.final, name) == pytest.approx(out[-1, ro.OUTPUTS[name]], abs=1e-6)


def test_per_scenario_figures_are_independent_forward_runs(
    worst: robust.Result, scenarios: list[Case]
):
    report = worst.robust
    labels = [r.scenario for r in report.scenarios]  # default: where each differs from BASE
    assert labels == [
        {"mechanics": {"friction_coefficient": mu}} if mu != 0.15 else {}
        for mu in robust.DEFAULT_FRICTIONS
    ]
    for case, sc in zip(scenarios, report.scenarios, strict=True):
        rob, nom = sc.robust, sc.nominal
        run = simulate(case, worst.tip_back_deg, worst.toe_in_deg, history_every=case.steps)
        assert abs(rob.tip_deg - run.final.tip_deg) <= 1e-9
        assert abs(rob.rotation_deg - run.final.rotation_deg) <= 1e-9
        n = report.nominal_bends
        run = simulate(case, n.tip_back_deg, n.toe_in_deg, history_every=case.steps)
        assert abs(nom.tip_deg - run.final.tip_deg) <= 1e-9
        assert abs(nom.rotation_deg - run.final.rotation_deg) <= 1e-9


def test_no_nearby_bends_have_a_smaller_worst_case(worst: robust.Result, scenarios: list[Case]):
    centre = np.array([worst.tip_back_deg, worst.toe_in_deg])
    offsets = np.array([(dx, dy) for dx in (-0.05, 0.0, 0.05) for dy in (-0.05, 0.0, 0.05)])
    res = _residuals(scenarios, centre + offsets)
    worst_at = np.abs(res).max(axis=(1, 2))
    assert worst_at[4] == pytest.approx(worst.robust.worst_robust.abs_max_deg, abs=1e-9)
    assert worst_at.min() >= worst_at[4] - 1e-7


def test_mean_square_is_stationary_and_beats_nominal(scenarios: list[Case]):
    r = robust.optimise(BASE, scenarios, robust.Options(measure="mean_square", max_wall_s=SLOW_OK))
    assert r.success, r.message

    def mean_square(bends: np.ndarray) -> np.ndarray:
        return (_residuals(scenarios, bends) ** 2).sum(axis=2).mean(axis=1)

    h = 1e-3
    b = np.array([r.tip_back_deg, r.toe_in_deg])
    pts = np.array([b + [h, 0], b - [h, 0], b + [0, h], b - [0, h], b])
    f = mean_square(pts)
    grad = np.array([(f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)])
    assert np.abs(grad).max() < 1e-4
    n = r.robust.nominal_bends
    assert f[4] <= mean_square(np.array([[n.tip_back_deg, n.toe_in_deg]]))[0] + 1e-12
    assert f[4] == pytest.approx(r.objective_value, rel=1e-9)


def test_a_scenario_with_another_step_count_is_refused(scenarios: list[Case]):
    other = robust.scenario_case(BASE, {"steps": 1000})
    with pytest.raises(ValueError, match=r"scenarios\[1\]\.steps"):
        robust.optimise(BASE, [scenarios[0], other])


def test_a_single_scenario_is_the_nominal_problem():
    r = robust.optimise(BASE, [BASE], robust.Options(measure="worst", max_wall_s=SLOW_OK))
    assert r.robust.worst_robust.abs_max_deg < 1e-6
    assert r.tip_back_deg == pytest.approx(r.robust.nominal_bends.tip_back_deg, abs=1e-4)
    assert r.robust.scenarios[0].scenario == {}


def _nlp_parameters(weight_tip: float, weight_rotation: float) -> tuple[int, np.ndarray]:
    """(scenario count, NLP parameter vector) of the default scenarios, their constants at
    zero bends, as ``robust.optimise`` packs them."""
    from solver.forward import sensitivity

    scenarios = [robust.scenario_case(BASE, o) for o in robust.default_scenarios()]
    params = [prm.parameter_vector(c) for c in scenarios]
    constants = sensitivity.augmented_constants_function()
    p = robust.nlp_parameters(len(params)).pack(
        scenario_params=np.concatenate(params),
        scenario_constants=np.concatenate(
            [constants(v, np.zeros(2)).full().ravel() for v in params]
        ),
        weight_tip=weight_tip,
        weight_rotation=weight_rotation,
    )
    return len(params), p


_Z = (np.array([0.0, 0.0]), np.array([1.15, 0.99]), np.array([2.5, -0.3]))


def test_shared_constants_give_the_same_terms_as_the_parameters():
    """The per-solve constants with only the bend rows set per iteration are the derived
    constants at those bends: the terms agree bit for bit with the parameter path."""
    n, p = _nlp_parameters(1.0, 2.0)
    for z in _Z:
        fast = robust._scenario_terms(BASE.steps, n, False, True)(z, p)
        plain = robust._scenario_terms(BASE.steps, n, False, False)(z, p)
        for a, b in zip(fast, plain, strict=True):
            assert np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")
def test_the_compiled_steps_library_gives_the_terms_of_casadis_virtual_machine():
    """The solve's terms through the compiled sensitivity steps library (lane groups and
    points left over, on two threads) equal CasADi's virtual machine bit for bit."""
    from solver.forward import sensitivity

    n, p = _nlp_parameters(1.5, 0.5)
    assert sensitivity.final_library().wait(300), "the steps library was never built"
    terms = robust._Terms(BASE.steps, n, True, True)
    assert terms.fast()
    reference = robust._scenario_terms(BASE.steps, n, False, True)
    for z in _Z:
        for a, b in zip(terms(z, p), reference(z, p), strict=True):
            assert np.array_equal(a, np.asarray(b))


def test_the_base_check_equals_a_run_of_the_base_case(worst: robust.Result, scenarios: list[Case]):
    """The answer's final state and closure, whether taken from the scenario that is the base
    case (friction 0.15, as here) or run on its own (a base case no scenario repeats), equal
    ``simulate`` of the base case at the answer's bends, field by field."""
    assert any(s == BASE for s in scenarios)  # the twin path
    other = [s for s in scenarios if s != BASE]
    alone = robust.optimise(BASE, other, robust.Options(measure="worst", max_wall_s=SLOW_OK))
    for r in (worst, alone):
        run = simulate(BASE, r.tip_back_deg, r.toe_in_deg, history_every=BASE.steps)
        assert r.final == run.final
        assert (r.steps_completed, r.closed_space, r.closed_at_step) == (
            run.steps_completed,
            run.closed_space,
            run.closed_at_step,
        )
