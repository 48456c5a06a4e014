"""Axis values of a bend grid (solver.studies.grid)."""

from __future__ import annotations

import numpy as np
import pytest

from solver.studies.grid import MAX_COUNT, axis_count, axis_values


@pytest.mark.parametrize(
    "start, stop, step, count",
    [
        (0.0, 25.0, 1.0, 26),
        (0.0, 0.3, 0.1, 4),  # 0.3 / 0.1 is 2.9999999999999996: the stop is still included
        (5.0, 5.0, 1.0, 1),
        (0.0, 0.99, 1.0, 1),
        (3.0, 1.0, 1.0, 0),
    ],
)
def test_counts_and_values(start, stop, step, count):
    assert axis_count(start, stop, step) == count
    if count:
        values = axis_values(start, stop, step)
        assert len(values) == count and values[0] == start
        assert np.allclose(np.diff(values), step)


def test_a_vanishing_step_saturates_instead_of_overflowing():
    assert axis_count(0.0, 400.0, 5e-324) == MAX_COUNT
    assert axis_count(-1e308, 1e308, 1e-300) == MAX_COUNT
    with pytest.raises(ValueError):
        axis_count(0.0, 1.0, 0.0)
