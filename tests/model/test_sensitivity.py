"""Tangent-linear rollout: its Jacobian against finite differences and CasADi's own AD."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.engine.jit import jit_available
from solver.forward import rollout as ro
from solver.forward import sensitivity
from solver.model import parameters as prm
from solver.model.case import Case

N = 300


@pytest.mark.parametrize("bends_deg", [(0.0, 0.0), (11.5, 9.9), (20.0, 2.0)])
def test_jacobian_matches_central_differences(bends_deg):
    params = prm.parameter_vector(Case.model_validate({"steps": N}))
    bends = np.radians(bends_deg)
    angles, jac = sensitivity.angles_and_jacobian_function(N, False)(params, bends)
    angles, jac = np.asarray(angles), np.asarray(jac)
    plain = ro.rollout_function(N, False)

    def outputs(b: np.ndarray) -> np.ndarray:
        _, out = plain(params, b)
        return np.asarray(out)[[ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]], :]

    np.testing.assert_allclose(angles, outputs(bends), rtol=1e-12, atol=1e-12)
    # the smooth contact corners are 1e-4 rad and 1e-6 N wide: a small step resolves them
    h = 1e-8
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        fd = (outputs(bends + step) - outputs(bends - step)) / (2 * h)  # deg per rad
        got = jac[2 * k : 2 * k + 2, :]
        scale = np.max(np.abs(fd))
        np.testing.assert_allclose(got, fd, rtol=0, atol=1e-5 * scale)


def test_final_jacobian_matches_casadi_forward_mode():
    params = prm.parameter_vector(Case.model_validate({"steps": N}))
    bends = np.radians([12.0, 5.0])
    _, jac = sensitivity.angles_and_jacobian_function(N, False)(params, bends)
    final_jac = np.asarray(jac)[:, -1].reshape(2, 2, order="F")
    _, reference = ro.final_angles_jacobian_function(N, False)(params, bends)
    np.testing.assert_allclose(final_jac, np.degrees(np.asarray(reference)), rtol=1e-9)


def test_compiled_equals_virtual_machine():
    if not jit_available():
        pytest.skip("no C compiler on this machine: only the virtual machine runs")
    params = prm.parameter_vector(Case.model_validate({"steps": N}))
    bends = np.radians([12.0, 5.0])
    a = [np.asarray(x) for x in sensitivity.angles_and_jacobian_function(N, True)(params, bends)]
    b = [np.asarray(x) for x in sensitivity.angles_and_jacobian_function(N, False)(params, bends)]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * math.pi)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("n_steps", [1, 250, 1500])
def test_the_final_only_function_is_the_last_column_of_the_per_step_one(compiled, n_steps):
    if compiled and not jit_available():
        pytest.skip("no C compiler")
    case = Case.model_validate({"steps": n_steps, "mechanics": {"bent_rest_shape": True}})
    params = prm.parameter_vector(case)
    for bends_deg in ((0.0, 0.0), (11.5, 9.9), (25.0, 3.0)):
        bends = np.radians(bends_deg)
        a, j = sensitivity.angles_and_jacobian_function(n_steps, compiled)(params, bends)
        a_f, j_f = sensitivity.final_angles_and_jacobian_function(n_steps, compiled)(params, bends)
        assert np.array_equal(a_f.full().ravel(), a.full()[:, -1])
        assert np.array_equal(j_f.full().ravel(), j.full()[:, -1])


@pytest.mark.skipif(not jit_available(), reason="no C compiler")
def test_the_compiled_steps_library_equals_the_virtual_machine():
    """``final_terms`` through the steps library (7 runs: one lane group and three points
    on their own) against ``final_core`` mapped on CasADi's virtual machine: bit for bit."""
    case = Case()
    rng = np.random.default_rng(11)
    bends = np.radians(rng.uniform(0.0, 25.0, (2, 7)))
    f = sensitivity.augmented_constants_function()
    q = np.column_stack([f(prm.parameter_vector(case), b).full().ravel() for b in bends.T])
    assert sensitivity.final_library().wait(300), "the steps library was never built"
    angles, jac = sensitivity.final_terms(q, N, True, threads=2)
    ref_angles, ref_jac = sensitivity.final_core(N, False).map(7)(q)
    assert np.array_equal(angles, ref_angles.full())
    assert np.array_equal(jac, ref_jac.full())
