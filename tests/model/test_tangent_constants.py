"""The constants' directions (the lane libraries' inputs) compiled against CasADi's virtual
machine: bit for bit, for 1 to 7 directions padded to the compiled 3 or 7, on random cases."""

from __future__ import annotations

import numpy as np
import pytest

from solver.engine import jit
from solver.forward import tangent
from solver.model import parameters as prm
from solver.model.case import Case
from tests.model.cases import random_case_fields
from tests.model.test_tangents import _every_mechanism_case

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")


def _loaded() -> None:
    """Start (or load) the builds and wait for both libraries (compiled once per machine:
    about 1 and 2 minutes at -O1 on 2 cores; every later run loads them)."""
    tangent.start_directions_build()
    assert tangent.wait_directions_build(900.0), "the constants' directions never compiled"


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("everything", [False, True], ids=["drawn", "every_mechanism"])
def test_compiled_constant_directions_equal_the_virtual_machine(seed, everything):
    _loaded()
    rng = np.random.default_rng(seed)
    case = (
        _every_mechanism_case(rng, 300)
        if everything
        else Case.model_validate(random_case_fields(rng))
    )
    params = prm.parameter_vector(case)
    bends = rng.uniform(-0.2, 0.2, 2)
    for nd in range(1, 8):
        dparams = rng.normal(size=(params.size, nd))
        dbends = rng.normal(size=(2, nd))
        q, dq = tangent.lane_inputs(params, bends, dparams, dbends)
        q_vm, dq_vm = tangent.constant_directions(nd)(params, bends, dparams, dbends)
        assert np.array_equal(q, q_vm.full().ravel()), nd
        assert np.array_equal(dq, dq_vm.full().T), nd


def test_more_than_seven_directions_run_on_the_virtual_machine():
    _loaded()
    params = prm.parameter_vector(Case.model_validate(random_case_fields(np.random.default_rng(5))))
    dparams = np.eye(params.size)[:, :9]
    q, dq = tangent.lane_inputs(params, np.zeros(2), dparams, np.zeros((2, 9)))
    q_vm, dq_vm = tangent.constant_directions(9)(params, np.zeros(2), dparams, np.zeros((2, 9)))
    assert dq.shape == (9, q.size) and np.array_equal(dq, dq_vm.full().T)
