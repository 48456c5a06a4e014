"""The compiled points library gives CasADi's own numbers, bit for bit, on any number of
threads; the batch uses it once it is built and CasADi's map before."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest

from solver import batch, jit, points
from solver import parameters as prm
from solver.case import Case

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")


def _ready(lib: points.Library, timeout_s: float = 120.0) -> points.Library:
    deadline = time.monotonic() + timeout_s
    while not lib.ready:
        assert time.monotonic() < deadline, "the points library was never built"
        time.sleep(0.05)
    return lib


def test_a_small_function_over_points_equals_casadi_on_any_thread_count(tmp_path, monkeypatch):
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    f = ca.Function("points_probe", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(x[2]))])
    lib = _ready(points.Library(f))
    inputs = np.random.default_rng(3).normal(size=(3, 11))
    expected = f.map(11)(inputs).full()
    for threads in (1, 2, 3, 20):
        assert np.array_equal(lib.run(inputs, threads), expected), threads
    y = ca.SX.sym("y")
    with pytest.raises(ValueError, match="one input and one output"):
        points.Library(ca.Function("two_inputs", [x, y], [x * y]))


def test_the_batch_record_steps_through_the_library_equal_casadis_map(monkeypatch):
    case = Case()
    p = prm.parameter_vector(case)
    rng = np.random.default_rng(5)
    bends = np.radians(rng.uniform(0.0, 25.0, (2, 9)))
    q = batch.constants(p, bends, 2)
    f = batch._record_steps(case.steps)
    lib = _ready(points.library(f))
    expected = batch._mapped(case.steps, 9, 2)(q).full()
    assert np.array_equal(lib.run(q, 2), expected)
    assert np.array_equal(lib.run(q, 1), expected)
    # and the records the batch answers through it are those of CasADi's map
    fast = batch.final_records(p, bends, case.steps)
    monkeypatch.setattr(points.Library, "ready", property(lambda self: False))  # CasADi's map
    slow = batch.final_records(p, bends, case.steps)
    for name in batch.FIELDS:
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.error == slow.error
