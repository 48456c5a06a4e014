"""The caveat list: what to know before acting on an answer, one shape in every answer."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

CAVEAT_CODES: dict[str, str] = {
    "space_closed": "the bracket met the loop before case.steps: values are at the closure",
    "bend_taken_as_zero": "a bend member was not given and was taken as 0",
    "input_unused": "an input of the request does not enter this answer",
    "model_assumption": "what the numbers assume (the model, the run, the statistics)",
    "points_closed_space": "map points whose run closed the space before case.steps",
    "points_rejected": "map points (or sweep rows) the model rejects; their values are null",
    "fit_time_limit": "the fit stopped at the time limit: no fitted values",
    "fit_not_converged": "the fit did not converge: its values are not a result",
    "observation_space_closed": "an observation's run closed the space; residuals after it "
    "compare with the closed state",
    "observation_bends_empty": "an observation gave no bends: taken as no bends (0)",
    "parameters_not_identifiable": "the data cannot fix some fitted parameters",
    "tooth_not_modelled": "the anatomy's tooth is not the modelled mandibular first molar",
    "axes_estimated": "the tooth's axes were estimated from its shape (give them to be sure)",
    "tooth_mirrored": "the tooth was mirrored into the model's right-handed frame",
    "cervical_line_assumed": "no cervical line was given: a default crown height was taken",
    "inclination_not_reported": "no occlusal plane was given: no crown inclination",
}
"""Every caveat code and what it means (stable: a client may switch on them; new codes may
be added, so a client must accept a code it does not know)."""


class Caveat(BaseModel):
    """Something to know before acting on the answer."""

    code: str = Field(
        description="Stable machine-readable code: "
        + "; ".join(f"{c} ({m})" for c, m in CAVEAT_CODES.items())
        + ". New codes may be added.",
        examples=["space_closed"],
    )
    message: str = Field(description="The caveat in one sentence, with units.")
    field: str | None = Field(
        description="The request field it concerns, dotted (e.g. bends.toe_in_deg, "
        "case.loop.distance_from_molar_bracket_mm); null when it concerns no one field."
    )


CAVEATS_DESCRIPTION = (
    "What to know before acting on this answer, each {code, message, field}: the space closed "
    "before the last step, a bend member taken as 0, an input that does not enter this "
    "answer, what the numbers assume. Empty when there is nothing to say. Same name and "
    "shape in every answer."
)


def caveat(code: str, message: str, field: str | None = None) -> dict[str, Any]:
    """One caveat as JSON (``code`` must be one of ``CAVEAT_CODES``)."""
    if code not in CAVEAT_CODES:
        raise ValueError(f"unknown caveat code {code!r}")
    return {"code": code, "message": message, "field": field}


def deprecated_notes() -> Any:
    """The old sentence list (``warnings`` / ``assumptions``): the caveats' messages, kept
    for existing clients and marked deprecated in the schema."""
    return Field(
        default_factory=list,
        description="Deprecated: the messages of `caveats`, kept for existing clients. Use "
        "`caveats`.",
        json_schema_extra={"deprecated": True},
    )


def _require_caveats(schema: dict[str, Any]) -> None:
    required = schema.setdefault("required", [])
    if "caveats" not in required:
        required.append("caveats")


ANSWER_CONFIG = ConfigDict(json_schema_extra=_require_caveats)
"""``model_config`` of an answer: ``caveats`` (filled in after the run, so it has a
default in Python) is required in the published schema: every answer carries it."""


def caveats_field() -> Any:
    """The ``caveats`` field of an answer."""
    return Field(default_factory=list, description=CAVEATS_DESCRIPTION)
