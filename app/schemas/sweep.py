"""POST /v1/sweep: the request is ``SweepSpec`` (``solver.api``, the sweep file's JSON, re-exported
here), the answer the sweep's table."""

from __future__ import annotations

from pydantic import BaseModel, Field

from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field, deprecated_notes
from solver.api import SweepSpec

__all__ = ["SWEEP_EXAMPLES", "SweepResponse", "SweepSpec"]


class SweepResponse(BaseModel):
    """The sweep's table: one row per case, in row order."""

    model_config = ANSWER_CONFIG

    columns: list[str] = Field(
        description="Column names: row, each varied input by its path, tip_back_deg and "
        "toe_in_deg (the bend angles used), then tip_deg (+ mesial crown), rotation_deg (+ "
        "mesial-in), mesial_mm, buccal_mm, extrusion_mm (+ occlusal), net_force_N, friction_N, "
        "steps_completed, closed_space and error."
    )
    rows: list[list[float | int | bool | str | None]] = Field(
        description="The rows; a case the model rejects has its error and null outputs."
    )
    row_count: int = Field(description="Rows.")
    error_count: int = Field(description="Rows the model rejected.")
    caveats: list[Caveat] = caveats_field()
    assumptions: list[str] = deprecated_notes()


SWEEP_EXAMPLES = {
    "friction_by_tip_back": {
        "summary": "Friction 0.1 to 0.3 by tip-back 0 to 20 deg (cartesian, 15 rows)",
        "value": {
            "vary": {
                "mechanics.friction_coefficient": [0.1, 0.2, 0.3],
                "bends.tip_back_deg": {"start": 0, "stop": 20, "num": 5},
            },
            "bends": {"toe_in_deg": 5.0},
        },
    },
    "random_population": {
        "summary": "200 random cases near the paper's (seeded)",
        "value": {
            "vary": {
                "mechanics.friction_coefficient": {"start": 0.1, "stop": 0.3},
                "mechanics.protraction_force_N": {"start": 1.0, "stop": 3.0},
                "bends.m1_Nmm": {"start": 150, "stop": 300},
                "bends.m2_Nmm": {"start": 0, "stop": 200},
            },
            "sampling": "random",
            "samples": 200,
            "seed": 7,
        },
    },
}
