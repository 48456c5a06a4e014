"""Random cases near the paper's, shared by the random-case sweeps."""

from __future__ import annotations

import numpy as np


def random_case_fields(rng: np.random.Generator) -> dict:
    """Friction, force, bracket width and loop diameter drawn in that order (a case dict)."""
    return {
        "mechanics": {
            "friction_coefficient": float(rng.uniform(0.05, 0.3)),
            "protraction_force_N": float(rng.uniform(1.0, 3.0)),
        },
        "brackets": {"molar_bracket_width_mm": float(rng.uniform(3.0, 5.0))},
        "loop": {"diameter_mm": float(rng.uniform(2.0, 4.0))},
    }
