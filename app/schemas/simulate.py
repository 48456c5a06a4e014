"""POST /v1/simulate and /v1/simulate/plot: the forward run and its figure."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.schemas.bends import BENDS_DESCRIPTION, BendAngles, BendInput, Bends
from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field, deprecated_notes
from app.schemas.common import (
    CASE_SHA256_DESCRIPTION,
    MODEL_VERSION_DESCRIPTION,
    TRAVEL_DESCRIPTION,
    CaseBody,
)


class ToothState(BaseModel):
    """The molar after a step; displacements are of the bracket centre (x mesial, y buccal, z
    occlusal)."""

    tip_deg: float = Field(description="Tip, deg; positive = mesial crown tip.")
    rotation_deg: float = Field(description="Rotation, deg; positive = mesial-in.")
    mesial_mm: float = Field(description="Bracket displacement along x, mm; positive = mesial.")
    extrusion_mm: float = Field(description="Bracket displacement along z, mm; + = occlusal.")
    buccal_mm: float = Field(description="Bracket displacement along y, mm; + = buccal.")
    net_force_N: float = Field(description="Mesial net force on the molar, P minus friction, N.")
    friction_N: float = Field(description="Friction between wire and slot, N.")
    anchorage_mesial_mm: float = Field(
        description="Anchorage unit's movement at the premolar bracket along x, mm; negative = "
        "distal = anchorage loss (0 with case.anchorage.mode 'fixed')."
    )
    anchorage_extrusion_mm: float = Field(
        description="Anchorage unit's movement at the premolar bracket along z, mm; + occlusal."
    )
    anchorage_tip_deg: float = Field(
        description="Anchorage unit's tip, deg; + mesial crown (towards the midline), "
        "- distal (into the space)."
    )
    molar_to_anchorage_ratio: float | None = Field(
        description="Molar's mesial movement over the anchorage's distal movement, both at "
        "their brackets; null while the anchorage has not moved distally (the fixed clamp)."
    )
    tip_tooth_deg: float = Field(
        description="Tip in the tooth's own frame, deg: about the molar's buccolingual axis "
        "(the occlusal y turned about x by minus case.molar.crown_inclination_deg); + mesial "
        "crown. Equals tip_deg when the crown is not inclined or "
        "case.molar.crown_sets_tooth_frame is false."
    )
    rotation_tooth_deg: float = Field(
        description="Rotation in the tooth's own frame, deg: about the molar's long axis; "
        "+ mesial-in. Equals rotation_deg when the crown is not inclined or "
        "case.molar.crown_sets_tooth_frame is false."
    )


class HistoryRow(ToothState):
    """The molar after step ``step``."""

    step: int = Field(description="Remodelling step.")


class SimulateRequest(CaseBody):
    """Forward simulation request."""

    bends: BendInput = Field(default_factory=BendAngles, description=BENDS_DESCRIPTION)
    history_every: int = Field(
        10,
        ge=1,
        le=1_000_000,
        description="Record every k-th step (the last completed step is always recorded); "
        "1 gives every step.",
        examples=[50],
    )


class SimulateResponse(BaseModel):
    """A forward run over case.steps remodelling steps."""

    model_config = ANSWER_CONFIG

    final: ToothState = Field(description="The molar after the last completed step.")
    history: list[HistoryRow] = Field(description="The molar every history_every steps.")
    bends: Bends = Field(description="The bends used, in both forms.")
    steps_completed: int = Field(description="Steps run (fewer than asked if space closed).")
    closed_space: bool = Field(description="True when the bracket reached the loop.")
    closed_at_step: int | None = Field(description="Step at which the bracket met the loop.")
    travel_available_mm: float = Field(description=TRAVEL_DESCRIPTION)
    caveats: list[Caveat] = caveats_field()
    warnings: list[str] = deprecated_notes()
    timing_ms: float = Field(description="Solver wall time, ms.")
    model_version: str = Field(description=MODEL_VERSION_DESCRIPTION)
    case_sha256: str = Field(description=CASE_SHA256_DESCRIPTION)


SIMULATE_EXAMPLES = {
    "no_bends": {"summary": "The paper's case without bends", "value": {"history_every": 100}},
    "paper_bodily": {
        "summary": "The paper's bodily case, bends as angles (11.5 / 9.9 deg)",
        "value": {
            "bends": {"kind": "angles", "tip_back_deg": 11.5, "toe_in_deg": 9.9},
            "history_every": 100,
        },
    },
    "paper_moments": {
        "summary": "Bends as the paper's moment pairs (m1 = 200, m2 = 60 N mm)",
        "value": {
            "bends": {"kind": "moments", "m1_Nmm": 200.0, "m2_Nmm": 60.0},
            "history_every": 100,
        },
    },
}


class PlotRequest(SimulateRequest):
    """The body of /v1/simulate plus the image format and the unbent overlay."""

    format: Literal["png", "svg"] = Field(
        "png",
        description="Image format: 'png' (1000 x 750 px) or 'svg' (text kept as text).",
        examples=["png"],
    )
    compare_without_bends: bool = Field(
        False,
        description="Overlay the same case run without bends (dashed).",
        examples=[True],
    )


PLOT_EXAMPLES = {
    "paper_bodily_compare": {
        "summary": "The paper's bodily bends (11.5 / 9.9 deg) against no bends, PNG",
        "value": {
            "bends": {"kind": "angles", "tip_back_deg": 11.5, "toe_in_deg": 9.9},
            "history_every": 10,
            "compare_without_bends": True,
        },
    },
    "no_bends_svg": {
        "summary": "The paper's case without bends, SVG",
        "value": {"history_every": 10, "format": "svg"},
    },
}
