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
