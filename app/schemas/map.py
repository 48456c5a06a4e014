"""Request and response bodies of the bend map (/v1/map, /v1/map/plot)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field, deprecated_notes
from app.schemas.choice import choice, require_kind
from app.schemas.common import CaseBody, StrictBody
from solver.api import axis_count


def _ordered(start: float, stop: float) -> None:
    if not start <= stop:
        raise PydanticCustomError(
            "start_not_above_stop", f"start ({start}) must not exceed stop ({stop})"
        )


class AngleRange(StrictBody):
    """Bend angles from ``start`` to ``stop`` (included when on the grid) every ``step``, deg."""

    start: float = Field(0.0, ge=-45, le=45, description="First value, deg.", examples=[0.0])
    stop: float = Field(25.0, ge=-45, le=45, description="Last value, deg.", examples=[25.0])
    step: float = Field(1.0, gt=0, le=90, description="Spacing, deg.", examples=[1.0])

    @model_validator(mode="after")
    def _ordered(self) -> AngleRange:
        _ordered(self.start, self.stop)
        return self


class MomentRange(StrictBody):
    """Moment pairs from ``start`` to ``stop`` (included when on the grid) every ``step``, N mm."""

    start: float = Field(0.0, ge=-2000, le=2000, description="First value, N mm.")
    stop: float = Field(400.0, ge=-2000, le=2000, description="Last value, N mm.")
    step: float = Field(16.0, gt=0, le=4000, description="Spacing, N mm.")

    @model_validator(mode="after")
    def _ordered(self) -> MomentRange:
        _ordered(self.start, self.stop)
        return self


class AngleGrid(StrictBody):
    """The grid as bend angles (what a clinician bends), deg; positive opposes tip / rotation."""

    model_config = ConfigDict(json_schema_extra=require_kind)

    kind: Literal["angles"] = Field(
        "angles",
        description="'angles': this form (required by the schema; a body without "
        "it is told by its keys).",
    )

    tip_back_deg: AngleRange = Field(default_factory=AngleRange, description="Tip-back axis.")
    toe_in_deg: AngleRange = Field(default_factory=AngleRange, description="Toe-in axis.")


class MomentGrid(StrictBody):
    """The grid as the paper's moment pairs m1 (tip-back) and m2 (toe-in), N mm."""

    model_config = ConfigDict(json_schema_extra=require_kind)

    kind: Literal["moments"] = Field(
        "moments",
        description="'moments': this form (required by the schema; a body without "
        "it is told by its keys).",
    )

    m1_Nmm: MomentRange = Field(default_factory=MomentRange, description="m1 axis.")
    m2_Nmm: MomentRange = Field(default_factory=MomentRange, description="m2 axis.")


GRID_BOTH_FORMS_MESSAGE = (
    "give an angle grid or a moment grid, not both: tip_back_deg and toe_in_deg ranges (deg), "
    "or m1_Nmm and m2_Nmm ranges (N mm)"
)


_GRID_KINDS = {"angles": AngleGrid, "moments": MomentGrid}

GridInput = choice(_GRID_KINDS, "angles_or_moments", GRID_BOTH_FORMS_MESSAGE)
"""A grid as angle ranges (``kind`` "angles") or moment ranges (``kind`` "moments"); without
``kind`` told by its keys, so a fault is reported against the form meant, once."""


class MapRequest(CaseBody):
    """A case and a grid of bends."""

    grid: GridInput = Field(
        default_factory=AngleGrid,
        description='{"kind": "angles", tip_back_deg, toe_in_deg} ranges (deg) or {"kind": '
        '"moments", m1_Nmm, m2_Nmm} ranges (N mm), each {start, stop, step}; default 0 to 25 '
        "deg every 1 deg on both (676 points).",
    )

    def axis_ranges(
        self,
    ) -> tuple[
        tuple[float, float, float], tuple[float, float, float], Literal["angles", "moments"]
    ]:
        """(first axis, second axis, 'angles' or 'moments'), each (start, stop, step)."""
        g = self.grid
        if isinstance(g, MomentGrid):
            a, b, axes = g.m1_Nmm, g.m2_Nmm, "moments"
        else:
            a, b, axes = g.tip_back_deg, g.toe_in_deg, "angles"
        return (a.start, a.stop, a.step), (b.start, b.stop, b.step), axes  # type: ignore

    def point_count(self) -> int:
        """Grid points (the product of the two axis counts)."""
        first, second, _ = self.axis_ranges()
        return axis_count(*first) * axis_count(*second)


class MapPointError(BaseModel):
    """A grid point the model rejects (its values are null)."""

    i: int = Field(description="Index along tip-back (m1).")
    j: int = Field(description="Index along toe-in (m2).")
    message: str = Field(description="Why the run has no physical meaning.")


class MapResponse(BaseModel):
    """Final states on the grid; every 2-D array is indexed [i][j], i along tip-back (m1), j
    along toe-in (m2). Signs as the API's frame: tip + = mesial crown tip, rotation + =
    mesial-in, mesial + = towards the premolar."""

    model_config = ANSWER_CONFIG

    axes: Literal["angles", "moments"] = Field(description="How the grid was given.")
    tip_back_deg: list[float] = Field(description="Tip-back of each i, deg.")
    toe_in_deg: list[float] = Field(description="Toe-in of each j, deg.")
    m1_Nmm: list[float] = Field(description="Moment pair m1 of each i, N mm.")
    m2_Nmm: list[float] = Field(description="Moment pair m2 of each j, N mm.")
    tip_deg: list[list[float | None]] = Field(description="Final tip, deg; null if rejected.")
    rotation_deg: list[list[float | None]] = Field(description="Final rotation, deg.")
    mesial_mm: list[list[float | None]] = Field(description="Final mesial movement, mm.")
    net_force_N: list[list[float | None]] = Field(description="Final net mesial force, N.")
    steps_completed: list[list[int]] = Field(description="Steps run at each point.")
    closed_space: list[list[bool]] = Field(description="True where the bracket met the loop.")
    upright_points: int = Field(description="Points with |tip| and |rotation| within 1 deg.")
    points: int = Field(description="Grid points.")
    steps_requested: int = Field(description="case.steps, the run length of every point.")
    rejected: list[MapPointError] = Field(description="Points the model rejects.")
    caveats: list[Caveat] = caveats_field()
    assumptions: list[str] = deprecated_notes()
    compiled: bool = Field(description="True when the runs were compiled C code.")
    threads: int = Field(description="Threads the evaluation used.")
    timing_ms: float = Field(description="Wall time of the vectorised evaluation, ms.")


MAP_EXAMPLES = {
    "default": {"summary": "The paper's case, 0 to 25 deg every 1 deg (676 points)", "value": {}},
    "moments": {
        "summary": "The paper's moment pairs, m1 0-400 and m2 0-200 N mm",
        "value": {
            "grid": {
                "kind": "moments",
                "m1_Nmm": {"start": 0, "stop": 400, "step": 20},
                "m2_Nmm": {"start": 0, "stop": 200, "step": 10},
            }
        },
    },
    "high_friction": {
        "summary": "Friction 0.3, 0 to 20 deg every 0.5 deg",
        "value": {
            "case": {"mechanics": {"friction_coefficient": 0.3}},
            "grid": {
                "kind": "angles",
                "tip_back_deg": {"start": 0, "stop": 20, "step": 0.5},
                "toe_in_deg": {"start": 0, "stop": 20, "step": 0.5},
            },
        },
    },
}


class MapPlotRequest(MapRequest):
    """The body of /v1/map plus the image format and which points to mark."""

    format: Literal["png", "svg"] = Field("png", description="'png' (900 x 750 px) or 'svg'.")
    mark_optimum: bool = Field(
        True, description="Solve for the optimal bends (objective 'final') and mark them."
    )


MAP_PLOT_EXAMPLES = {
    "default_png": {"summary": "The paper's case, PNG", "value": {}},
    "svg": {"summary": "The paper's case, SVG", "value": {"format": "svg"}},
}
