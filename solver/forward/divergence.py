"""When a forward run has no physical meaning: the verdict ``simulate`` and the batch share.

The remodelling rule ``x+ = x + Kinv F(x)`` is explicit: with a tooth far more compliant
than the wire, each step overshoots the wire's equilibrium. The run then blows up
(non-finite, or turns the molar beyond the small-rotation model), or, held by the bracket's
play and friction, oscillates without end: tip or rotation change direction at most steps.
A run is rejected when

- any state or output is not finite;
- |tip| or |rotation| exceeds ``MAX_ANGLE_DEG`` at any step;
- more than ``MAX_REVERSAL_FRACTION`` of the completed steps reverse the change of tip or of
  rotation (both changes above ``REVERSAL_FLOOR_DEG``): an oscillating run;
- the overshoot factor of the step map at the final state exceeds 1
  (``solver.forward.rollout.overshoot_factor``).

Measured on 150 random cases (PDL 0.01 to 5 MPa, friction 0 to 0.4, force 0.5 to 4 N,
wires 0.016 to 0.019 x 0.022 to 0.025 in, bends 0 to 25 deg): the runs that converge
reverse at 0.33 % of their steps at most (the paper's case: 1 step of 1500); the
oscillating ones at 9 % to 99 %. Before the reversal test, 3 of them (PDL 0.015 to
0.025 MPa, 46 % to 90 % reversals) passed as answers.
"""

from __future__ import annotations

import math

MAX_ANGLE_DEG = 60.0
"""Largest |tip| or |rotation| a run may reach (small-rotation model), deg."""
MAX_REVERSAL_FRACTION = 0.05
"""Largest share of completed steps that may reverse the change of tip or rotation."""
REVERSAL_FLOOR_DEG = 1e-6
"""Changes of tip or rotation smaller than this (deg) never count as a reversal."""

DIVERGED = (
    "the remodelling steps diverge for this case: the tooth is too compliant for the wire, so "
    "each step overshoots; stiffen the PDL (or the substructure matrix) or soften the wire"
)


def verdict(
    finite: bool, turned_deg: float, reversals: int, steps_completed: int, overshoot: float
) -> str | None:
    """None for a valid run, else the reason it is rejected (starting with ``DIVERGED``).

    ``turned_deg``: largest |tip| or |rotation| over the steps; ``reversals``: the larger of
    the counts of steps reversing the change of tip and of rotation; ``overshoot``: the
    overshoot factor at the final state.
    """
    if not finite:
        return DIVERGED + " (non-finite state)"
    if turned_deg > MAX_ANGLE_DEG:
        return DIVERGED + (
            f" (the molar would turn by {turned_deg:.3g} deg, beyond the "
            f"small-rotation model's {MAX_ANGLE_DEG:g} deg)"
        )
    if reversals > MAX_REVERSAL_FRACTION * max(steps_completed, 1):
        return DIVERGED + (
            f" (the run oscillates: {reversals} of its {steps_completed} steps reverse the "
            "change of tip or rotation)"
        )
    if not math.isfinite(overshoot) or overshoot > 1.0:
        return DIVERGED + f" (step overshoot factor {overshoot:.3g} > 1)"
    return None


def reversals(angles_deg) -> int:
    """Steps that reverse the change of each column of ``angles_deg`` (steps x k, the run
    from the unloaded start at 0); the largest count over the columns."""
    import numpy as np

    a = np.asarray(angles_deg, dtype=float).reshape(len(angles_deg), -1)
    d = np.diff(np.vstack([np.zeros((1, a.shape[1])), a]), axis=0)
    big = np.abs(d) > REVERSAL_FLOOR_DEG
    flips = (d[1:] * d[:-1] < 0) & big[1:] & big[:-1]
    return int(flips.sum(axis=0).max()) if len(flips) else 0
