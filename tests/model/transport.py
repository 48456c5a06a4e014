"""A 6x6 stiffness carried from the CR to the bracket by hand (for checks of the code's own
``solver.model.pdl.stiffness_about``)."""

from __future__ import annotations

import numpy as np


def stiffness_at_bracket_by_hand(k_cr: np.ndarray, r_cr_mm: np.ndarray) -> np.ndarray:
    """``G^T K G`` with ``G`` written out: a motion ``(u, w)`` about the bracket (origin) moves
    the CR by ``u + w x r_cr``, so ``G = [[I, A], [0, I]]`` with ``A w = w x r_cr``."""
    rx, ry, rz = (float(v) for v in r_cr_mm)
    g = np.eye(6)
    # w x r = (wy rz - wz ry, wz rx - wx rz, wx ry - wy rx)
    g[:3, 3:] = [[0.0, rz, -ry], [-rz, 0.0, rx], [ry, -rx, 0.0]]
    return g.T @ np.asarray(k_cr, dtype=float) @ g
