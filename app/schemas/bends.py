"""Bends in a request (angles or moment pairs, told by ``kind`` or by their keys) and in an
answer (both)."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    model_serializer,
)

from app.schemas.choice import choice, require_kind
from app.schemas.common import StrictBody


class SuggestedBends(BaseModel):
    """Beam-theory bends: the predicted tip and rotation with play, to be bent in reverse."""

    tip_back_deg: float = Field(description="Tip-back bend, deg (positive opposes mesial tip).")
    toe_in_deg: float = Field(description="Toe-in bend, deg (positive opposes mesial-in rotation).")


class _BendForm(StrictBody):
    """One form of the bends; a member left out is taken as 0 and named in the answer."""

    model_config = ConfigDict(json_schema_extra=require_kind)

    def taken_as_zero(self) -> list[str]:
        """The members this request did not give (taken as 0), in field order."""
        return [
            name
            for name in type(self).model_fields
            if name != "kind" and name not in self.model_fields_set
        ]

    @model_serializer(mode="wrap")
    def _only_given(self, handler: SerializerFunctionWrapHandler) -> dict[str, float | str]:
        # Dump ``kind`` and only the members the client gave: a worker re-validating the
        # dump still knows which were taken as 0.
        return {k: v for k, v in handler(self).items() if k == "kind" or k in self.model_fields_set}


class BendAngles(_BendForm):
    """Bends as angles, what a clinician bends (degrees; positive opposes tip / rotation)."""

    kind: Literal["angles"] = Field(
        "angles",
        description="'angles': this form. Required by the schema; a body without it "
        "is told by its keys.",
    )

    tip_back_deg: float = Field(
        0.0, ge=-45, le=45, description="Tip-back bend, deg.", examples=[11.5]
    )
    toe_in_deg: float = Field(0.0, ge=-45, le=45, description="Toe-in bend, deg.", examples=[9.9])


class BendMoments(_BendForm):
    """Bends as the paper's moment pairs m1 (tip-back) and m2 (toe-in), N mm."""

    kind: Literal["moments"] = Field(
        "moments",
        description="'moments': this form. Required by the schema; a body without "
        "it is told by its keys.",
    )

    m1_Nmm: float = Field(
        0.0,
        ge=-2000,
        le=2000,
        description="Tip-back moment pair m1 = beta_tb E Iy / h, N mm.",
        examples=[200.0],
    )
    m2_Nmm: float = Field(
        0.0,
        ge=-2000,
        le=2000,
        description="Toe-in moment pair m2 = beta_ti E Iz / h, N mm.",
        examples=[60.0],
    )


BOTH_FORMS_MESSAGE = (
    "give angles or moments, not both: tip_back_deg and toe_in_deg (deg), or m1_Nmm and "
    "m2_Nmm (N mm)"
)


_BEND_KINDS = {"angles": BendAngles, "moments": BendMoments}

BendInput = choice(_BEND_KINDS, "angles_or_moments", BOTH_FORMS_MESSAGE)
"""Bends as angles (``kind`` "angles") or as moment pairs (``kind`` "moments"); without
``kind`` the form is told by the keys given: errors name only the form that was meant, and
keys of both forms are one error, ``angles_or_moments``. A member left out is 0
(``taken_as_zero()``). Use it wherever a request carries bends."""


BENDS_DESCRIPTION = (
    'Bends as angles {"kind": "angles", tip_back_deg, toe_in_deg} or as moment pairs '
    '{"kind": "moments", m1_Nmm, m2_Nmm}, not both. A member left out is taken as 0 and the '
    "answer says so (bends.taken_as_zero and caveats, code bend_taken_as_zero). Without "
    "kind the server tells the form by the keys. Default: no bends."
)


def bends_note(taken_as_zero: list[str]) -> str | None:
    """The sentence that says which bend members were not given and were taken as 0."""
    if not taken_as_zero:
        return None
    return f"{' and '.join(taken_as_zero)} not given: taken as 0"


class Bends(BaseModel):
    """Bends in both forms (h per plane: case.mechanics bend_element_length_tip_mm / _toe_mm,
    default bend_element_length_mm)."""

    tip_back_deg: float = Field(description="Tip-back bend, deg (positive opposes mesial tip).")
    toe_in_deg: float = Field(description="Toe-in bend, deg (positive opposes mesial-in).")
    m1_Nmm: float = Field(description="Tip-back moment pair m1 = beta_tb E Iy / h, N mm.")
    m2_Nmm: float = Field(description="Toe-in moment pair m2 = beta_ti E Iz / h, N mm.")
    taken_as_zero: list[str] = Field(
        default_factory=list,
        description="Bend members the request did not give, taken as 0 (e.g. ['toe_in_deg']).",
    )
