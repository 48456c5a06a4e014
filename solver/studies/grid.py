"""Evenly spaced axis values of a bend grid (pure arithmetic, no CasADi)."""

from __future__ import annotations

import math

import numpy as np

_SLACK = 1e-9
"""Relative slack so that a stop on the grid up to rounding is included."""

MAX_COUNT = 10**15
"""Counts are saturated here (a step so small that the count overflows): far above any limit."""


def axis_count(start: float, stop: float, step: float) -> int:
    """Number of values ``start, start + step, ...`` not beyond ``stop`` (0 if stop < start)."""
    if not step > 0:
        raise ValueError(f"step must be positive, got {step}")
    if stop < start:
        return 0
    spans = (stop - start) / step
    if not spans < MAX_COUNT:  # also inf
        return MAX_COUNT
    return math.floor(spans + _SLACK) + 1


def axis_values(start: float, stop: float, step: float) -> np.ndarray:
    """The values ``start + k step`` for k = 0 .. axis_count - 1."""
    count = axis_count(start, stop, step)
    if count < 1:
        raise ValueError(f"stop ({stop}) must not be below start ({start})")
    return start + step * np.arange(count)
