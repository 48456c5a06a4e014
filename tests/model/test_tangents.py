"""Tangent directions as lanes (``solver.engine.tangents``): value and derivatives against
CasADi's own forward mode (``Function.forward``) on the virtual machine, bit for bit, on a
probe step and on the rollout with every mechanism on; and the same numbers without the
lane copy."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest

from solver.engine import jit, lanes, points, steps, tangents
from solver.forward import rollout as ro
from solver.forward import sensitivity
from solver.model import parameters as prm
from solver.model.case import Case
from tests.model import probes
from tests.model.cases import random_case_fields

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")

EVERYTHING = {
    "anchorage": {"mode": "reciprocal"},
    "loop": {"helix_offset_mm": 0.635},
    "mechanics": {"bent_rest_shape": True},
    "molar": {"pdl_turns_with_tooth": True},
}


def _ready(lib: tangents.Tangents) -> tangents.Tangents:
    return probes.ready(lib, "tangent", 300.0)


def _forward(step: ca.Function, final: ca.Function, n_steps: int) -> tuple[ca.Function, ...]:
    """``q -> final(n_steps steps from zero)`` as CasADi builds it (``steps.roll``, MX, the
    virtual machine) and its forward mode along one direction of ``q``."""
    f = probes.runs(step, final, n_steps)
    return f, f.forward(1)


def _reference(step, final, q: np.ndarray, seeds: np.ndarray, n_steps: int):
    """(values (n_out, n), derivatives (nd, n_out, n)) from CasADi's ``forward``."""
    f, fwd = _forward(step, final, n_steps)
    values = np.column_stack([f(q[:, j]).full().ravel() for j in range(q.shape[1])])
    derivs = np.stack(
        [
            np.column_stack(
                [
                    fwd(q[:, j], values[:, j], seeds[d, :, j]).full().ravel()
                    for j in range(q.shape[1])
                ]
            )
            for d in range(seeds.shape[0])
        ]
    )
    return values, derivs


def test_the_probe_steps_directions_equal_casadis_forward_mode(tmp_path, monkeypatch):
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(tmp_path))
    step, final = probes.probe("tangent_probe", smooth=True)
    lib = _ready(tangents.Tangents(step, final))
    assert lib.lanes == lanes.LANES
    rng = np.random.default_rng(7)
    q = rng.uniform(0.05, 0.4, size=(2, 3))
    for nd in (1, 2, 4, 6):  # one lane group per run, two with six directions
        seeds = rng.standard_normal((nd, 2, 3))
        for n_steps in (0, 1, 23):
            expected = _reference(step, final, q, seeds, n_steps)
            for threads in (1, 2, 5):
                got = lib.run(q, seeds, n_steps, threads)
                for a, b in zip(got, expected, strict=True):
                    assert np.array_equal(a, b), (nd, n_steps, threads)
    with pytest.raises(ValueError, match="seeds must be"):
        lib.run(q, np.zeros((2, 3, 3)), 5)


def test_without_the_lane_copy_every_direction_runs_alone_with_the_same_numbers(
    tmp_path, monkeypatch
):
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(tmp_path))

    def unsupported(*args):
        raise lanes.Unsupported("not this code")

    monkeypatch.setattr(lanes, "lane_function", unsupported)
    step, final = probes.probe("tangent_probe_alone", smooth=True)
    lib = _ready(tangents.Tangents(step, final))
    assert lib.lanes == 1
    rng = np.random.default_rng(8)
    q = rng.uniform(0.05, 0.4, size=(2, 2))
    seeds = rng.standard_normal((3, 2, 2))
    expected = _reference(step, final, q, seeds, 17)
    for a, b in zip(lib.run(q, seeds, 17, 2), expected, strict=True):
        assert np.array_equal(a, b)


def test_the_shared_lane_rewrite_runs_the_value_once_and_refuses_unknown_code():
    step, final = probes.probe("tangent_probe_code", smooth=True)
    t_step, _ = tangents.tangent_functions(step, final)
    generator = ca.CodeGenerator("tangent_probe_code.c", {"with_header": False})
    generator.add(t_step)
    source = generator.dump()
    code = lanes.lane_function(source, t_step.name(), 4, "probe", shared=(3, 2))
    assert "log1p(" in code and "loopbend_lanes_t" in code
    # every libm call is on the value alone: scalar code, once per call
    assert all("_s" in line.split("=")[0] for line in code.splitlines() if "log1p(" in line)
    broken = source.replace("if (res[0]!=0) res[0][0]=", "res[0][0]=", 1)
    with pytest.raises(lanes.Unsupported):
        lanes.lane_function(broken, t_step.name(), 4, "probe", shared=(3, 2))
    with pytest.raises(ValueError, match="shared entries"):
        points.Steps(t_step, t_step, shared=(7, 0))
    mx = ca.Function("mx_step", [ca.MX.sym("z", 3), ca.MX.sym("q", 2)], [ca.MX.zeros(3)])
    with pytest.raises(ValueError, match="SX function"):
        tangents.Tangents(mx, mx)


def _every_mechanism_case(rng: np.random.Generator, n_steps: int) -> Case:
    fields = random_case_fields(rng)
    for key, value in EVERYTHING.items():
        fields.setdefault(key, {}).update(value)
    fields["steps"] = n_steps
    return Case.model_validate(fields)


def test_the_rollouts_final_angles_and_bend_jacobian_equal_casadis_forward_mode():
    """Random cases with every mechanism on: the final angles and their bend Jacobian of
    ``sensitivity.final_terms`` (the nominal and robust solves' terms, through the library)
    against ``forward`` of the rollout built from CasADi's pieces, the constants' bend
    directions included, on the virtual machine: bit for bit."""
    n_steps = 120
    lib = sensitivity.final_library()
    assert lib.wait(300), "the tangent library was never built"
    assert lib.lanes == lanes.LANES  # the rollout's tangent step gets its shared lane copy
    rng = np.random.default_rng(23)
    p = ca.MX.sym("params", prm.PARAMS.size)
    b = ca.MX.sym("bends_rad", prm.BENDS.size)
    step, read = sensitivity._value_functions()
    z = steps.roll(step, ca.MX(ca.DM.zeros(ro.STATE.size)), ro.derived_function()(p, b), n_steps)
    whole = ca.Function("whole", [p, b], [read(z[0], ro.derived_function()(p, b))])
    fwd = whole.forward(1)
    f = sensitivity.augmented_constants_function()
    for _ in range(4):
        params = prm.parameter_vector(_every_mechanism_case(rng, n_steps))
        assert not ro.bends_enter_as_entries(params)
        columns = [np.radians(rng.uniform(0.0, 25.0, 2)) for _ in range(3)]
        q = np.column_stack([f(params, bends).full().ravel() for bends in columns])
        angles, jac = sensitivity.final_terms(q, n_steps, True, threads=2)
        for j, bends in enumerate(columns):
            value = whole(params, bends).full().ravel()
            assert np.array_equal(angles[:, j], value)
            for d in range(2):
                seed = np.eye(2)[d]
                dref = fwd(params, bends, value, np.zeros(prm.PARAMS.size), seed).full().ravel()
                assert np.array_equal(jac[2 * d : 2 * d + 2, j], dref), (j, d)


def test_the_answers_sensitivity_directions_equal_the_tangent_rollouts():
    """``tangent.final_directions`` through the final-state lane library (seven directions:
    two lane groups) against ``tangent.final_function`` on the virtual machine."""
    from solver.forward import tangent

    lib = tangent.final_state_library()
    assert lib.wait(300), "the tangent library was never built"
    assert lib.lanes == lanes.LANES
    rng = np.random.default_rng(29)
    n_steps = 90
    for _ in range(2):
        params = prm.parameter_vector(_every_mechanism_case(rng, n_steps))
        bends = np.radians(rng.uniform(0.0, 25.0, 2))
        dp = rng.standard_normal((prm.PARAMS.size, 7)) * (np.abs(params)[:, None] + 1e-3)
        db = rng.standard_normal((2, 7))
        got = tangent.final_directions(n_steps, params, bends, dp, db)
        _, expected = tangent.final_function(n_steps, 7, False)(params, bends, dp, db)
        assert np.array_equal(got, expected.full())


@pytest.mark.parametrize("every_mechanism", [True, False])
def test_a_calibrations_values_and_jacobian_in_lanes_equal_the_virtual_machines(every_mechanism):
    """The fit's model values and d values / d log theta at observed steps 1, 40 and 90 of
    three observations (one of them in moments), through the lane library and through
    ``tangent.outputs_function`` on the virtual machine (with the bent rest shape off, the
    lanes take the constants at zero bends with the bend rows set)."""
    from solver.forward import tangent
    from solver.solves import calibrate as cal

    assert tangent.quantities_library().wait(300), "the tangent library was never built"
    rng = np.random.default_rng(31)
    case = (
        _every_mechanism_case(rng, 90)
        if every_mechanism
        else Case.model_validate({**random_case_fields(rng), "steps": 90})
    )
    observations = [
        cal.Observation(
            (
                cal.Measurement("tip_deg", 1.0, 0.1, 1),
                cal.Measurement("rotation_deg", 1.0, 0.1, 40),
                cal.Measurement("net_force_N", 1.0, 0.1),
            ),
            angles_deg=(12.0, 4.0),
        ),
        cal.Observation((cal.Measurement("mesial_mm", 0.1, 0.01, 40),), moments_Nmm=(90.0, 40.0)),
        cal.Observation((cal.Measurement("tip_deg", 1.0, 0.1),), angles_deg=(3.0, 8.0), steps=60),
    ]
    fit = [
        cal.FitParameter("friction_coefficient", 0.05, 0.5, 0.2),
        cal.FitParameter("pdl_youngs_modulus_MPa", 0.05, 1.0, 0.3),
        cal.FitParameter("cr_apical_mm", 4.0, 12.0, 8.0),
    ]
    lanes_problem = cal._Problem(case, observations, fit, {}, None)
    vm_problem = cal._Problem(case, observations, fit, {}, False)
    assert lanes_problem._lanes() is not None and vm_problem._lanes() is None
    for z in (np.log([0.2, 0.3, 8.0]), np.log([0.12, 0.6, 6.5])):
        for a, b in zip(lanes_problem.model(z), vm_problem.model(z), strict=True):
            assert np.array_equal(a, b)


def test_the_compiled_constants_equal_the_virtual_machines():
    """``sensitivity.augmented_constants`` (the compiled library) against
    ``augmented_constants_function`` on CasADi's virtual machine, bit for bit, on random
    cases and bends, with every mechanism on and off."""
    sensitivity.start_constants_build()
    build = sensitivity._augmented_constants_build()
    deadline = time.monotonic() + 600.0
    while not build.ready:
        assert time.monotonic() < deadline, "the compiled constants were never built"
        time.sleep(0.05)
    assert build.get() is not sensitivity.augmented_constants_function()
    rng = np.random.default_rng(23)
    vm = sensitivity.augmented_constants_function()
    for k in range(6):
        case = (
            _every_mechanism_case(rng, 1500)
            if k % 2
            else Case.model_validate(random_case_fields(rng))
        )
        params = prm.parameter_vector(case)
        bends = np.radians(rng.uniform(-5.0, 15.0, 2))
        got = sensitivity.augmented_constants(params, bends)
        assert got.shape == (vm.size1_out(0), 1)
        assert np.array_equal(got, vm(params, bends).full())
