"""Calibration (MODEL.md 5.3): synthetic recovery with known parameters and noise, the
standard errors against the spread of repeated noisy fits, and an unidentifiable pair.

The observations are made by the forward model (``solver.forward.simulate``, an independent path
from the tangent-linear rollout the fit uses) with known parameters, plus Gaussian noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from solver.forward import rollout as ro
from solver.forward import tangent
from solver.forward.simulate import simulate
from solver.model.case import Case
from solver.solves import calibrate as cal
from solver.solves import catalogue as cat

TRUE = {"friction_coefficient": 0.22, "pdl_youngs_modulus_MPa": 0.2, "cr_apical_mm": 8.0}
BENDS = [(0.0, 0.0), (10.0, 3.0), (14.0, 6.0), (6.0, 8.0)]
NOISE_DEG = 0.1


@pytest.fixture(scope="module")
def truth_runs():
    ro.mark_hot(Case().steps)  # compiled, as in the service
    tangent.mark_hot(Case().steps)
    true_case = cat.with_values(Case(), TRUE)
    return [simulate(true_case, tb, ti, history_every=500) for tb, ti in BENDS]


def _observations(runs, rng, noise=NOISE_DEG):
    out = []
    for (tb, ti), run in zip(BENDS, runs, strict=True):
        ms = tuple(
            cal.Measurement(q, getattr(rec, q) + noise * rng.standard_normal(), NOISE_DEG, rec.step)
            for rec in run.history
            for q in ("tip_deg", "rotation_deg")
        )
        out.append(cal.Observation(ms, angles_deg=(tb, ti)))
    return out


def _fit_parameters(names, case=None):
    case = case or Case()
    values = cat.values(case)
    return [
        cal.FitParameter(
            n, *cat.CATALOGUE[cat.INDEX[n]].default_bounds(), float(values[cat.INDEX[n]])
        )
        for n in names
    ]


def test_noise_free_observations_are_recovered_exactly(truth_runs):
    r = cal.fit(
        Case(), _observations(truth_runs, np.random.default_rng(0), 0.0), _fit_parameters(TRUE)
    )
    assert r.success, r.message
    for p in r.parameters:
        assert p.value == pytest.approx(TRUE[p.name], rel=1e-6)


def test_noisy_fit_recovers_each_parameter_within_three_standard_errors(truth_runs):
    r = cal.fit(Case(), _observations(truth_runs, np.random.default_rng(7)), _fit_parameters(TRUE))
    assert r.success, r.message
    assert r.identifiability.identifiable, r.identifiability.messages
    for p in r.parameters:
        assert abs(p.value - TRUE[p.name]) <= 3.0 * p.standard_error, p
    # the calibrated case carries the fitted values and reproduces the residuals
    fitted = {p.name: p.value for p in r.parameters}
    assert cat.values(r.case)[cat.INDEX["cr_apical_mm"]] == fitted["cr_apical_mm"]
    last = next(
        x for x in r.residuals if x.observation == 1 and x.step == 1500 and x.quantity == "tip_deg"
    )
    rerun = simulate(r.case, *BENDS[1], history_every=1500).final
    assert rerun.tip_deg == pytest.approx(last.model, abs=1e-9)


@pytest.mark.slow
def test_standard_errors_agree_with_the_spread_of_repeated_noisy_fits(truth_runs):
    rng = np.random.default_rng(2024)
    values, errors = [], []
    for _ in range(20):
        r = cal.fit(Case(), _observations(truth_runs, rng), _fit_parameters(TRUE))
        assert r.success
        values.append([p.value for p in r.parameters])
        errors.append([p.standard_error for p in r.parameters])
    spread = np.std(values, axis=0, ddof=1)
    ratio = np.median(errors, axis=0) / spread
    print("SE / spread:", dict(zip(TRUE, ratio.round(3), strict=True)))
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio


def test_force_scale_and_friction_on_final_angles_only_are_flagged():
    true_case = cat.with_values(Case(), {"friction_coefficient": 0.22, "protraction_force_N": 2.3})
    rng = np.random.default_rng(1)
    obs = []
    for tb, ti in BENDS[:3]:
        f = simulate(true_case, tb, ti, history_every=1500).final
        obs.append(
            cal.Observation(
                (
                    cal.Measurement(
                        "tip_deg", f.tip_deg + NOISE_DEG * rng.standard_normal(), NOISE_DEG
                    ),
                    cal.Measurement(
                        "rotation_deg",
                        f.rotation_deg + NOISE_DEG * rng.standard_normal(),
                        NOISE_DEG,
                    ),
                ),
                angles_deg=(tb, ti),
            )
        )
    r = cal.fit(Case(), obs, _fit_parameters(["friction_coefficient", "protraction_force_N"]))
    ident = r.identifiability
    assert not ident.identifiable
    pairs = [p[:2] for p in ident.correlated_pairs]
    assert ("friction_coefficient", "protraction_force_N") in pairs
    assert any("friction_coefficient" in m and "protraction_force_N" in m for m in ident.messages)


def test_a_fit_that_stops_early_reports_its_best_point(truth_runs):
    obs = _observations(truth_runs, np.random.default_rng(3))
    r = cal.fit(Case(), obs, _fit_parameters(TRUE), options=cal.Options(max_iterations=1))
    assert r.status == "max_iterations" and not r.success
    assert len(r.parameters) == 3 and all(np.isfinite(p.value) for p in r.parameters)


def test_element_lengths_are_not_identified_by_angle_bends(truth_runs):
    obs = _observations(truth_runs, np.random.default_rng(5))
    r = cal.fit(
        Case(), obs, _fit_parameters(["friction_coefficient", "bend_element_length_tip_mm"])
    )
    assert not r.identifiability.identifiable
    assert any("bend_element_length_tip_mm" in m for m in r.identifiability.messages)


def test_the_observations_closure_checks_equal_simulate():
    """``calibrate._runs`` through the compiled record steps (observations of two step
    counts, one closing mid-way, bends as angles and as moments) against ``simulate``."""
    from solver.engine.points import library
    from solver.forward import batch

    assert library(batch._record_step(), batch._record_final()).wait(300)
    assert batch.library_ready()
    case = Case.model_validate({"loop": {"distance_from_molar_bracket_mm": 7.0}})
    obs = [
        cal.Observation((cal.Measurement("tip_deg", 0.0, 0.1),), angles_deg=(0.0, 0.0), steps=300),
        cal.Observation(
            (cal.Measurement("tip_deg", 0.0, 0.1),), angles_deg=(5.0, 10.0), steps=3000
        ),
        cal.Observation(
            (cal.Measurement("tip_deg", 0.0, 0.1),), moments_Nmm=(60.0, 20.0), steps=300
        ),
    ]
    problem = cal._Problem(case, obs, _fit_parameters(["friction_coefficient"]), {}, None)
    runs = cal._runs(case, problem)
    closed = []
    for run, o in zip(runs, obs, strict=True):
        steps_case = case.model_copy(update={"steps": o.steps or case.steps})
        if o.moments_Nmm is None:
            want = simulate(steps_case, *o.angles_deg, history_every=steps_case.steps)
        else:
            m1, m2 = o.moments_Nmm
            want = simulate(steps_case, m1_Nmm=m1, m2_Nmm=m2, history_every=steps_case.steps)
        assert (run.steps, run.closed_space, run.closed_at_step) == (
            steps_case.steps,
            want.closed_space,
            want.closed_at_step,
        )
        closed.append(run.closed_space)
    assert True in closed and False in closed
