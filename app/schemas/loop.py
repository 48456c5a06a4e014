"""POST /v1/loop: the wire's force system at the bracket."""

from __future__ import annotations

from pydantic import BaseModel, Field

from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field
from app.schemas.common import CaseBody


class LoopRequest(CaseBody):
    """Loop force-system request."""

    bracket_position_mm: float = Field(
        0.0,
        ge=-5.0,
        le=40.0,
        description="Mesial travel of the molar bracket from its start (its x), mm.",
        examples=[0.0],
    )


class LoopResponse(BaseModel):
    """The wire's force system at the bracket."""

    model_config = ANSWER_CONFIG

    bracket_position_mm: float = Field(description="Bracket position along x, mm.")
    flexibility_matrix: list[list[float]] = Field(
        description="6x6 Cw: loads (Fx,Fy,Fz,Mx,My,Mz) to (ux,uy,uz,rx,ry,rz); mm, rad, N, N mm."
    )
    stiffness_dofs: list[str] = Field(description="Dofs of stiffness_matrix, in order.")
    stiffness_matrix: list[list[float]] = Field(
        description="Inverse of the transverse and rotational block of Cw (the wire slides "
        "freely along x)."
    )
    load_deflection_rate_N_per_mm: float = Field(
        description="Occlusal force per mm of occlusal bracket activation, rotation held, N/mm."
    )
    moment_to_force_ratio_mm: float = Field(
        description="My / Fz of that activation, mm (signed: x mesial, y buccal, z occlusal)."
    )
    caveats: list[Caveat] = caveats_field()
