"""Inverse solve: IPOPT bends against independent checks (MODEL.md section 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from solver.forward import rollout as ro
from solver.forward.reference import simulate_reference
from solver.forward.simulate import simulate
from solver.model import parameters as prm
from solver.model.bends import moments_from_angles
from solver.model.case import BendBounds, Case
from solver.solves import inverse
from solver.solves.inverse import Options, optimise
from tests.model.cases import random_case_fields


@pytest.fixture(scope="module", autouse=True)
def built_once():
    """As in a worker: the default step count is hot (compiled where a compiler exists)."""
    inverse.warm_up()


@pytest.fixture(scope="module")
def default_answer(built_once):
    return optimise(Case())


def test_default_case_converges_to_bodily_movement(default_answer):
    r = default_answer
    assert r.status == "converged" and r.success
    assert abs(r.verified_tip_deg) < 0.05
    assert abs(r.verified_rotation_deg) < 0.05
    assert 0 < r.iterations < 50


def test_verification_agrees_with_the_numpy_reference(default_answer):
    """The answer's bends through the plain NumPy reference (a second implementation of the
    rollout, solver.forward.reference), not through simulate(), which the solve itself uses:
    the molar ends upright there too, and the reported verification is what it computes."""
    r = default_answer
    case = Case()
    bends = prm.bend_vector(r.tip_back_deg, r.toe_in_deg)
    _, out = simulate_reference(prm.parameter_vector(case), bends, case.steps)
    tip_deg, rotation_deg = out[-1, ro.OUTPUTS["tip_deg"]], out[-1, ro.OUTPUTS["rotation_deg"]]
    assert abs(tip_deg) < 0.05 and abs(rotation_deg) < 0.05
    assert r.verified_tip_deg == pytest.approx(tip_deg, abs=1e-6)
    assert r.verified_rotation_deg == pytest.approx(rotation_deg, abs=1e-6)
    _, unbent = simulate_reference(prm.parameter_vector(case), np.zeros(2), case.steps)
    assert unbent[-1, ro.OUTPUTS["tip_deg"]] > 1.0  # without the bends the molar does tip


def test_moments_and_angles_are_consistent(default_answer):
    r = default_answer
    s = Case().section()
    m1, m2 = moments_from_angles(r.tip_back_deg, r.toe_in_deg, s.eiy_Nmm2, s.eiz_Nmm2, 1.0)
    assert m1 == pytest.approx(r.m1_Nmm, rel=1e-12)
    assert m2 == pytest.approx(r.m2_Nmm, rel=1e-12)


def test_nelder_mead_on_the_forward_model_finds_the_same_bends(default_answer):
    """A derivative-free search on the forward model alone reaches the same bends."""
    case = Case()
    params = prm.parameter_vector(case)
    rollout = ro.rollout_function(case.steps)

    def cost(bends_deg: np.ndarray) -> float:
        final, _ = rollout(params, np.radians(bends_deg))
        final = np.asarray(final).ravel()
        return math.degrees(final[4]) ** 2 + math.degrees(final[5]) ** 2

    start = np.array([default_answer.beam_tip_back_deg, default_answer.beam_toe_in_deg])
    nm = minimize(
        cost, start, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-10, "maxiter": 2000}
    )
    assert nm.fun < 1e-6
    assert nm.x[0] == pytest.approx(default_answer.tip_back_deg, abs=0.1)
    assert nm.x[1] == pytest.approx(default_answer.toe_in_deg, abs=0.1)


def _mean_squares(case: Case, tip_back_deg: float, toe_in_deg: float) -> np.ndarray:
    """(mean tip^2, mean rotation^2) over the steps, deg^2, from a forward run's history."""
    run = simulate(case, tip_back_deg=tip_back_deg, toe_in_deg=toe_in_deg, history_every=1)
    angles = np.array([(row.tip_deg, row.rotation_deg) for row in run.history if row.step > 0])
    assert len(angles) == case.steps
    return np.mean(angles**2, axis=0)


def test_trajectory_objective_keeps_the_tooth_more_upright(default_answer):
    """The trajectory objective is the mean over the steps of tip^2 + rotation^2 (weights 1):
    its answer has the smaller value of that sum than the final objective's answer, and the
    value IPOPT reports is the one a forward run's history gives."""
    case = Case()
    traj = optimise(case, Options(objective="trajectory"))
    assert traj.status == "converged" and traj.success
    upright = _mean_squares(case, traj.tip_back_deg, traj.toe_in_deg)
    final_only = _mean_squares(case, default_answer.tip_back_deg, default_answer.toe_in_deg)
    assert upright.sum() < final_only.sum()
    assert traj.objective_value == pytest.approx(upright.sum(), rel=1e-6)


WEIGHTINGS = ((10.0, 1.0), (1.0, 10.0))
"""(weight_tip, weight_rotation) pairs: tip-heavy, rotation-heavy."""


@pytest.fixture(scope="module")
def weighted_trajectories(built_once) -> dict[tuple[float, float], inverse.Result]:
    case = Case()
    return {
        w: optimise(case, Options(objective="trajectory", weight_tip=w[0], weight_rotation=w[1]))
        for w in WEIGHTINGS
    }


def test_trajectory_weights_act_on_their_own_angle(weighted_trajectories):
    """Weighting the tip more keeps the tip smaller (and lets the rotation grow) than
    weighting the rotation more: a swap of the two weights inverts both comparisons."""
    case = Case()
    tip_heavy, rotation_heavy = (weighted_trajectories[w] for w in WEIGHTINGS)
    assert tip_heavy.success and rotation_heavy.success
    a = _mean_squares(case, tip_heavy.tip_back_deg, tip_heavy.toe_in_deg)
    b = _mean_squares(case, rotation_heavy.tip_back_deg, rotation_heavy.toe_in_deg)
    assert a[0] < b[0] and a[1] > b[1]


def test_weighted_trajectory_answer_is_the_minimum_of_the_weighted_history(
    weighted_trajectories,
):
    """At the tip-heavy answer the weighted mean square computed from forward runs
    (10 tip^2 + rotation^2) matches IPOPT's objective and no nearby bend pair does better."""
    case = Case()
    w = np.array(WEIGHTINGS[0])
    r = weighted_trajectories[WEIGHTINGS[0]]
    centre = np.array([r.tip_back_deg, r.toe_in_deg])
    at_answer = float(w @ _mean_squares(case, *centre))
    assert r.objective_value == pytest.approx(at_answer, rel=1e-6)
    for offset in ((0.05, 0.0), (-0.05, 0.0), (0.0, 0.05), (0.0, -0.05)):
        assert float(w @ _mean_squares(case, *(centre + offset))) >= at_answer - 1e-9


def test_bounds_that_exclude_the_answer_are_reported(default_answer):
    assert default_answer.tip_back_deg > 6.0
    r = optimise(Case(), Options(bounds=BendBounds(tip_back_max_deg=5.0)))
    assert r.status == "bound_limited" and not r.success
    assert any("tip_back_max_deg" in b for b in r.active_bounds)
    assert "tip_back_max_deg" in r.message
    assert r.tip_back_deg == pytest.approx(5.0, abs=1e-4)
    assert r.verified_tip_deg > 0.05  # the tooth still tips: the bound holds it back


def test_impossible_time_limit_is_time_limit():
    r = optimise(Case(), Options(max_wall_s=1e-6))
    assert r.status == "time_limit" and not r.success
    assert math.isfinite(r.tip_back_deg) and math.isfinite(r.verified_tip_deg)


def test_iteration_limit_is_reported():
    r = optimise(Case(), Options(max_iterations=1))
    assert r.status == "max_iterations" and not r.success


def _random_case(rng: np.random.Generator) -> Case:
    return Case.model_validate(random_case_fields(rng))


@pytest.mark.slow  # a random-case sweep
def test_random_cases_converge_or_say_why():
    rng = np.random.default_rng(20261213)
    outcomes = []
    for _ in range(20):
        case = _random_case(rng)
        r = optimise(case)
        outcomes.append(r.status)
        if r.success:
            assert abs(r.verified_tip_deg) < 0.05, case
            assert abs(r.verified_rotation_deg) < 0.05, case
        else:
            assert r.status in {"bound_limited", "max_iterations", "time_limit", "failed"}
            assert r.message
    assert outcomes.count("converged") >= 15, outcomes


@pytest.mark.parametrize("bent_rest_shape", [False, True])
def test_the_final_terms_through_the_steps_library_equal_casadis(bent_rest_shape):
    """The ``final`` objective's terms through the compiled sensitivity steps library (the
    constants at zero bends with the bend rows set, or computed at the bends with the bent
    rest shape on) against the CasADi function on the virtual machine."""
    from solver.engine import jit
    from solver.forward import sensitivity

    if not jit.jit_available():
        pytest.skip("no C compiler")
    case = Case(mechanics={"bent_rest_shape": bent_rest_shape})
    n_steps = 200
    assert sensitivity.final_library().wait(300), "the steps library was never built"
    terms = inverse._FinalTerms(n_steps, True)
    assert terms.fast()
    reference = inverse._gauss_newton_terms("final", n_steps, False)
    p = inverse.NLP_PARAMS.pack(
        params=prm.parameter_vector(case),
        bend_element_length_tip_mm=case.mechanics.h_tip_mm(),
        bend_element_length_toe_mm=case.mechanics.h_toe_mm(),
        weight_tip=1.0,
        weight_rotation=2.0,
        frame_cos_sin=(np.cos(0.35), np.sin(0.35)),  # a tooth frame: both paths turn alike
    )
    for z in ([0.0, 0.0], [2.2, 1.7], [3.0, -1.0], [0.4, 2.6]):
        fast = terms(np.array(z), p)
        slow = [np.asarray(v) for v in reference(np.array(z), p)]
        for a, b in zip(fast, slow, strict=True):
            # the same numbers; the 2 x 2 products may round their last bit another way
            np.testing.assert_allclose(np.ravel(a), np.ravel(b), rtol=4e-16 * 8, atol=0.0)


def _bounded_only(case: Case, options: Options) -> np.ndarray:
    """The bends (m1, m2, N mm) of the bounded IPOPT solve alone, from the same start as
    ``optimise``: what the answer was before the unbounded first attempt."""
    from solver.model import beam

    s, h = case.section(), (case.mechanics.h_tip_mm(), case.mechanics.h_toe_mm())
    est = beam.estimate(case)
    lo, hi = inverse._moment_bounds(case, options.bounds)
    guess = options.initial_guess_deg or (est.suggested_tip_back_deg, est.suggested_toe_in_deg)
    z0 = np.clip(np.array(moments_from_angles(*guess, s.eiy_Nmm2, s.eiz_Nmm2, *h)) / 100.0, lo, hi)
    p = inverse.NLP_PARAMS.pack(
        params=prm.parameter_vector(case),
        bend_element_length_tip_mm=h[0],
        bend_element_length_toe_mm=h[1],
        weight_tip=options.weight_tip,
        weight_rotation=options.weight_rotation,
        frame_cos_sin=(1.0, 0.0),
    )
    solver = inverse._solver(
        options.objective,
        case.steps,
        options.max_wall_s,
        options.max_iterations,
        ro.should_compile(case.steps),
    ).nlpsol
    sol = solver(x0=z0, p=p, lbx=lo, ubx=hi)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    return inverse.M_SCALE_NMM * np.asarray(sol["x"]).ravel()


@pytest.mark.parametrize("objective", ["final", "trajectory"])
def test_the_unbounded_first_attempt_gives_the_bounded_solves_bends(objective):
    """Random cases, both objectives, and cases whose optimum lies beyond a bound: the
    answer's moment pairs equal those of the bounded solve alone to 1e-8 N mm (both converge
    to 1e-10), and the bound-limited cases still report their bound."""
    rng = np.random.default_rng(41)
    for _ in range(4):
        case = _random_case(rng)
        options = Options(objective=objective)
        r = optimise(case, options)
        assert r.status == "converged", r.message
        want = _bounded_only(case, options)
        assert np.allclose([r.m1_Nmm, r.m2_Nmm], want, rtol=0.0, atol=1e-8), (case, want)
    # a start the bounds clip (the bounded solve at once), and one inside them whose
    # unbounded optimum is not (the bounded solve after the first attempt)
    for bound_deg, guess in ((5.0, None), (11.0, (5.0, 3.0))):
        held = Options(
            objective=objective,
            bounds=BendBounds(tip_back_max_deg=bound_deg),
            initial_guess_deg=guess,
        )
        r = optimise(Case(), held)
        assert r.status == "bound_limited" and r.active_bounds == [
            f"tip_back_max_deg = {bound_deg:g}"
        ]
        assert np.allclose([r.m1_Nmm, r.m2_Nmm], _bounded_only(Case(), held), atol=1e-8)
