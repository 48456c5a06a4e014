"""The caveats of each answer, built from what the run reports (see app.schemas.caveats)."""

from __future__ import annotations

from collections.abc import Iterable

from app.schemas.bends import bends_note
from app.schemas.caveats import caveat

BEAM_UNUSED = {
    "case.loop.distance_from_molar_bracket_mm": "the closed form has no loop position: "
    "case.loop.distance_from_molar_bracket_mm (mm) does not enter it",
    "case.steps": "the closed form runs no remodelling steps: case.steps does not enter it",
    "case.molar.pdl": "the closed form has no periodontal ligament: case.molar.pdl does not "
    "enter it",
    "case.anchorage": "the closed form takes the premolar clamp as fixed: case.anchorage "
    "does not enter it",
}
"""Inputs /v1/beam ignores, each with the sentence that says so."""

LOOP_UNUSED = {
    "case.steps": "the force system is at one bracket position: case.steps does not enter it",
    "case.molar": "the force system is the wire's alone: case.molar (the tooth, its PDL) does "
    "not enter it",
    "case.anchorage": "the force system takes the premolar clamp as fixed: case.anchorage "
    "does not enter it",
    "case.mechanics.friction_coefficient": "the wire slides freely along x: "
    "case.mechanics.friction_coefficient does not enter the force system",
    "case.mechanics.protraction_force_N": "the force system is per unit load: "
    "case.mechanics.protraction_force_N (N) does not enter it",
}
"""Inputs /v1/loop ignores, each with the sentence that says so."""


def unused(sentences: dict[str, str]) -> list[dict]:
    """``input_unused`` caveats, one per field."""
    return [caveat("input_unused", message, field) for field, message in sentences.items()]


def taken_as_zero(members: list[str], prefix: str = "bends") -> list[dict]:
    """``bend_taken_as_zero`` caveats, one per member (``prefix.member``)."""
    if not members:
        return []
    message = bends_note(members) or ""
    return [caveat("bend_taken_as_zero", message, f"{prefix}.{m}") for m in members]


def closure(sentences: Iterable[str]) -> list[dict]:
    """``space_closed`` caveats from the run's closure sentences."""
    return [caveat("space_closed", s, "case.steps") for s in sentences]


def assumptions(
    sentences: Iterable[str], field: str | None = None, code: str = "model_assumption"
) -> list[dict]:
    """``code`` caveats (default ``model_assumption``) from sentences."""
    return [caveat(code, s, field) for s in sentences]


def map_notes(sentences: Iterable[str]) -> list[dict]:
    """The bend map's assumptions as caveats: closed and rejected points get their codes."""
    out = []
    for s in sentences:
        if "closed the space before" in s:
            out.append(caveat("points_closed_space", s, "case.steps"))
        elif "points are rejected" in s:
            out.append(caveat("points_rejected", s, "grid"))
        else:
            out.append(caveat("model_assumption", s))
    return out


def messages(caveats: list[dict]) -> list[str]:
    """The caveats' sentences (the deprecated ``warnings`` / ``assumptions`` lists)."""
    return [c["message"] for c in caveats]
