"""Issue 21: the loop's inclination (kinks about the loop's own axes) and the molar's crown
inclination (slot turned with the crown, angles in the tooth's own frame).

Independent checks: today's answers from a golden file written by main's code at 5212035
before these options existed (``data/make_golden_main.py``), the frame FE of the inclined
centerline, central differences, the NumPy reference, SciPy's ``Rotation`` and synthetic
recovery through calibration.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from solver.forward import rollout as ro
from solver.forward.reference import simulate_reference
from solver.forward.simulate import simulate
from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.centerline import centerline_samples, flexibility_matrix_general
from solver.model.section import Section
from solver.solves import calibrate as cal
from solver.solves import catalogue as cat
from tests.model.frame_fe import inclined_centerline_nodes, polyline_flexibility

GOLDEN = Path(__file__).with_name("data") / "golden_main_5212035.json"
SECTION = Section.from_inches(0.018, 0.025, 200.0, 0.3)
RIGID = (SECTION.eiy_Nmm2, SECTION.eiz_Nmm2, SECTION.gj_Nmm2, SECTION.ea_N)
BOTH_ON = {"loop": {"inclination_deg": -15.0}, "molar": {"crown_inclination_deg": -20.0}}


def _case(data: dict, steps: int) -> Case:
    return Case.model_validate({**data, "steps": steps})


@pytest.mark.parametrize("name", json.loads(GOLDEN.read_text()))
def test_cases_without_the_new_fields_reproduce_main_bit_for_bit(name):
    """Golden: main at 5212035 (before this change), the same cases and bends."""
    g = json.loads(GOLDEN.read_text())[name]
    case = _case(g["case"], g["steps"])
    final, outputs = ro.rollout_function(g["steps"], compiled=False)(
        prm.parameter_vector(case), prm.bend_vector(*g["bends_deg"])
    )
    outputs = np.asarray(outputs.full()).T
    for row, values in zip(g["rows"], g["outputs"], strict=True):
        for column, value in zip(g["columns"], values, strict=True):
            assert outputs[row, ro.OUTPUTS[column]] == float.fromhex(value), (row, column)
    assert np.asarray(final.full()).ravel().tolist() == [float.fromhex(v) for v in g["final_state"]]


def test_zero_inclinations_leave_the_tooth_frame_the_occlusal_one():
    run = simulate(_case({"molar": {"crown_inclination_deg": -20.0}}, 200), 8.0, 3.0)
    off = simulate(
        _case({"molar": {"crown_inclination_deg": -20.0, "crown_sets_tooth_frame": False}}, 200),
        8.0,
        3.0,
    )
    assert off.final.tip_tooth_deg == off.final.tip_deg
    assert off.final.rotation_tooth_deg == off.final.rotation_deg
    assert run.final.rotation_tooth_deg != pytest.approx(run.final.rotation_deg, abs=0.1)


@pytest.mark.parametrize("kappa_deg", [-15.0, -30.0, 12.0])
@pytest.mark.parametrize("xb", [0.0, 4.6])
def test_inclined_loop_flexibility_matches_the_frame_fe(kappa_deg, xb):
    kappa = math.radians(kappa_deg)
    model = flexibility_matrix_general(xb, 16.1, 10.5, 3.0, *RIGID, inclination_rad=kappa)
    nodes, hints, i_b = inclined_centerline_nodes(xb, 16.1, 10.5, 3.0, kappa)
    fe = polyline_flexibility(nodes, hints, i_b, SECTION.ea_N, SECTION.gj_Nmm2, *RIGID[:2])
    significant = np.abs(fe) > 1e-3 * np.sqrt(np.outer(np.diag(fe), np.diag(fe)))
    rel = np.abs(model - fe)[significant] / np.abs(fe)[significant]
    assert rel.max() < 1e-3, rel.max()
    # The inclination couples the planes: uy/Fz is no longer zero.
    assert abs(fe[1, 2]) > 1e-3 * math.sqrt(fe[1, 1] * fe[2, 2])


def test_negative_inclination_puts_the_apex_lingual_and_tip_back_derotates():
    samples, _ = centerline_samples(0.0, 16.1, 10.5, 3.0, inclination_rad=math.radians(-15.0))
    lowest = min(samples, key=lambda s: float(s[0][2]))
    assert float(lowest[0][1]) < -0.5  # apex about D sin 15 deg = 0.78 mm lingual
    # A tip-back alone (m1 = 200 N mm) leaves less mesial-in rotation with the apex lingual.
    flat = simulate(_case({}, 600), m1_Nmm=200.0, m2_Nmm=0.0).final.rotation_deg
    tilted = simulate(_case({"loop": {"inclination_deg": -15.0}}, 600), m1_Nmm=200.0, m2_Nmm=0.0)
    assert tilted.final.rotation_deg < flat - 1.0


def test_rollout_matches_the_numpy_reference_with_both_options_on():
    case = _case({**BOTH_ON, "mechanics": {"friction_coefficient": 0.2}}, 250)
    params, bends = prm.parameter_vector(case), prm.bend_vector(10.0, 4.0)
    final, outputs = ro.rollout_function(250, compiled=False)(params, bends)
    ref_final, ref_outputs = simulate_reference(params, bends, 250)
    outputs = np.asarray(outputs.full()).T
    scale = np.maximum(np.abs(ref_outputs).max(axis=0), 1.0)
    assert np.abs(outputs - ref_outputs).max(axis=0) / scale == pytest.approx(0.0, abs=1e-8)
    assert np.asarray(final.full()).ravel() == pytest.approx(ref_final, rel=1e-8, abs=1e-12)
    assert abs(ref_outputs[-1, ro.OUTPUTS["tip_tooth_deg"]]) > 0.1  # something to compare


def test_derivatives_in_the_new_parameters_match_central_differences():
    case = _case(BOTH_ON, 300)
    p0, bends = prm.parameter_vector(case), prm.bend_vector(10.0, 4.0)
    rows = [prm.PARAMS["loop_inclination_rad"], prm.PARAMS["crown_inclination_rad"]]
    p = ca.MX.sym("p", prm.PARAMS.size)
    f = ro.rollout_function(300, compiled=False)
    _, outputs = f(p, bends)
    y = outputs[[ro.OUTPUTS[n] for n in ("tip_deg", "rotation_tooth_deg")], -1]
    jac = ca.Function("d_angles_d_params", [p], [ca.jacobian(y, p)[:, rows]])(p0).full()
    for k, row in enumerate(rows):
        h = 1e-5
        up, down = p0.copy(), p0.copy()
        up[row] += h
        down[row] -= h
        y_up = f(up, bends)[1].full()[:, -1]
        y_down = f(down, bends)[1].full()[:, -1]
        pick = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_tooth_deg"]]
        fd = (y_up[pick] - y_down[pick]) / (2 * h)
        assert jac[:, k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.abs(jac).max())


def test_tooth_frame_angles_are_the_rotation_read_in_the_tooth_axes():
    """SciPy's Rotation: the rotation vector seen from axes turned by tau about x is
    ``R_tau^-1 R(theta) R_tau``'s rotation vector."""
    case = _case(BOTH_ON, 300)
    params, bends = prm.parameter_vector(case), prm.bend_vector(10.0, 4.0)
    final, outputs = ro.rollout_function(300, compiled=False)(params, bends)
    theta = np.asarray(final.full()).ravel()[ro.STATE["theta_rad"]]
    turn = Rotation.from_euler("x", -case.molar.crown_inclination_deg, degrees=True)
    seen = (turn.inv() * Rotation.from_rotvec(theta) * turn).as_rotvec()
    last = np.asarray(outputs.full())[:, -1]
    assert last[ro.OUTPUTS["tip_tooth_deg"]] == pytest.approx(math.degrees(seen[1]), rel=1e-10)
    assert last[ro.OUTPUTS["rotation_tooth_deg"]] == pytest.approx(
        -math.degrees(seen[2]), rel=1e-10
    )
    # and the long axis really leans lingually: the turned z has a negative y component
    assert turn.apply([0.0, 0.0, 1.0])[1] < 0.0


def test_calibration_recovers_a_known_inclination_within_its_standard_errors():
    truth = -12.0
    steps = 400
    case = _case({}, steps)
    true_case = _case({"loop": {"inclination_deg": truth}}, steps)
    rng = np.random.default_rng(21)
    sigma = 0.05
    observations = []
    for m1, m2 in ((0.0, 0.0), (200.0, 60.0), (320.0, 50.0), (150.0, 20.0)):
        final = simulate(true_case, m1_Nmm=m1, m2_Nmm=m2, history_every=steps).final
        ms = tuple(
            cal.Measurement(q, getattr(final, q) + sigma * rng.standard_normal(), sigma)
            for q in ("tip_deg", "rotation_deg")
        )
        observations.append(cal.Observation(ms, moments_Nmm=(m1, m2)))
    fit = [cal.FitParameter("loop_inclination_deg", -60.0, 60.0, 0.0)]
    result = cal.fit(case, observations, fit)
    p = result.parameters[0]
    assert result.status == "converged"
    assert p.standard_error is not None and 0.0 < p.standard_error < 2.0
    assert abs(p.value - truth) < 3.0 * p.standard_error, (p.value, p.standard_error)
    assert p.interval_low < truth < p.interval_high


def test_tooth_frame_observations_have_exact_jacobians_in_a_fitted_crown_inclination():
    case = _case({"molar": {"crown_inclination_deg": -20.0, "crown_turns_slot": False}}, 200)
    ms = tuple(cal.Measurement(q, 0.0, 0.5) for q in ("tip_tooth_deg", "rotation_tooth_deg"))
    obs = [cal.Observation(ms, moments_Nmm=(200.0, 60.0))]
    fit = [
        cal.FitParameter("crown_inclination_deg", -45.0, 45.0, -20.0),
        cal.FitParameter("loop_inclination_deg", -60.0, 60.0, -10.0),
    ]
    problem = cal._Problem(
        cat.with_values(case, {"loop_inclination_deg": -10.0}), obs, fit, {}, False
    )
    z = np.log(np.array([-20.0, -10.0]) - cal.origins(fit))
    y, jac = problem.model(z)
    final = simulate(
        cat.with_values(case, {"loop_inclination_deg": -10.0}), m1_Nmm=200.0, m2_Nmm=60.0
    ).final
    assert y == pytest.approx([final.tip_tooth_deg, final.rotation_tooth_deg], abs=1e-9)
    for j in range(2):
        h = 1e-5
        up, down = z.copy(), z.copy()
        up[j] += h
        down[j] -= h
        fd = (problem.model(up)[0] - problem.model(down)[0]) / (2 * h)
        assert jac[:, j] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.abs(jac).max())
