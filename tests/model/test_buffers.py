"""solver.engine.buffers: a call on raw buffers gives CasADi's own numbers."""

import casadi as ca
import numpy as np
import pytest

from solver.engine import buffers


def _function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2, 2)
    outputs = [ca.sin(x) @ ca.DM([[1.0, 2.0, 3.0, 4.0]]) + ca.sum1(ca.vec(y)), ca.det(y)]
    return ca.Function("f", [x, y], outputs)


def test_values_and_shapes_are_those_of_a_dm_call() -> None:
    rng = np.random.default_rng(3)
    f = _function()
    x, y = rng.normal(size=3), rng.normal(size=(2, 2))
    expected = [v.full() for v in f(x, y)]
    got = buffers.call(f, x, y)
    assert [g.shape for g in got] == [(3, 4), (1, 1)]
    for g, e in zip(got, expected, strict=True):
        assert np.array_equal(g, e)


def test_wrong_input_count_or_size_is_refused() -> None:
    f = _function()
    with pytest.raises(ValueError, match="takes 2 inputs"):
        buffers.call(f, np.zeros(3))
    with pytest.raises(ValueError, match="input 1"):
        buffers.call(f, np.zeros(3), np.zeros(3))
