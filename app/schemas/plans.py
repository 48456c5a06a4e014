"""/v1/plans: stored, immutable records of a request and its answer, and their reruns."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, Field, create_model

from app.registry import BY_NAME, PLAN_KINDS
from app.schemas.common import StrictBody

PlanKind = Literal[PLAN_KINDS]  # type: ignore[valid-type]
"""A kind a plan or a background job may hold: the plannable kinds of ``app.registry``."""


class PlanCreate(StrictBody):
    """A request to run and keep: its kind, the body its route takes, the clinic's id."""

    kind: PlanKind = Field(
        description="Which computation: the body of `request` is that of "
        "POST /v1/<kind>. A kind this version cannot run yet answers 422 "
        "`kind_unavailable`.",
        examples=["optimise"],
    )
    request: dict[str, Any] = Field(
        default_factory=dict,
        description="The body of the kind's own route ({} = the paper's "
        "case); stored with every default filled in.",
        examples=[{}],
    )
    reference: str | None = Field(
        None,
        min_length=1,
        max_length=128,
        pattern=r"^[\x21-\x7e]+$",
        description="The clinic's own opaque identifier of the case (e.g. a chart number "
        "hash). Never a name, birth date or other personal data: it is stored and listed "
        "as given (printable ASCII, no spaces).",
        examples=["case-2026-0042"],
    )


class PlanSummary(BaseModel):
    """A stored plan without its request and answer."""

    id: str = Field(description="The plan's id (opaque).")
    kind: PlanKind = Field(description="Which computation: POST /v1/<kind>.")
    reference: str | None = Field(description="The clinic's opaque identifier, as given.")
    client: str = Field(description="The client (API key's name) that owns the plan.")
    package_version: str = Field(description="loopbend version that computed it.")
    model_version: str = Field(description="Package version + short model fingerprint.")
    model_fingerprint: str = Field(
        description="SHA-256 of the solver's source, defaults and numerical libraries."
    )
    case_sha256: str = Field(description="SHA-256 of the case as canonical JSON.")
    requested_at: str = Field(description="When the request arrived (UTC, ISO 8601).")
    created_at: str = Field(description="When the record was stored (UTC, ISO 8601).")


class PlanRecordBase(PlanSummary):
    """An immutable plan: what was asked (defaults filled in) and what was answered."""

    request: dict[str, Any] = Field(description="The full request, every default filled in.")
    response: dict[str, Any] = Field(description="The full answer, as the kind's route gave it.")


def camel(kind: str) -> str:
    """``'map_plot'`` -> ``'MapPlot'``: a kind's name in a model name."""
    return "".join(part.capitalize() for part in kind.split("_"))


def per_kind(
    base: type[BaseModel], suffix: str, answer_field: str, optional: bool, doc: str
) -> Any:
    """A union of ``base`` per plannable kind (from ``app.registry``), discriminated on
    ``kind``: each variant's ``kind`` is that kind and ``answer_field`` its answer model
    (``| None`` when ``optional``), so a generated client parses a stored answer into it."""
    variants = []
    for kind in PLAN_KINDS:
        answer = BY_NAME[kind].response_model()
        answer_type = answer | None if optional else answer
        description = base.model_fields[answer_field].description
        variants.append(
            create_model(
                f"{camel(kind)}{suffix}",
                __base__=base,
                __doc__=doc.format(kind=kind),
                kind=(Literal[kind], Field(description=f"'{kind}': POST /v1/{kind}.")),
                **{answer_field: (answer_type, Field(description=description))},
            )
        )
    return Annotated[Union[tuple(variants)], Field(discriminator="kind")]  # noqa: UP007


PlanRecord = per_kind(
    PlanRecordBase,
    "PlanRecord",
    "response",
    False,
    "A stored {kind} plan: its request (defaults filled in) and the answer of POST /v1/{kind}.",
)
"""A plan record, typed by its ``kind``: ``response`` is that kind's answer model."""


class PlanPage(BaseModel):
    """A page of plans, newest first."""

    items: list[PlanSummary]
    next_cursor: str | None = Field(
        description="Pass as `cursor` for the next page; null at the end."
    )


class RerunSide(BaseModel):
    package_version: str
    model_version: str
    model_fingerprint: str
    response: dict[str, Any]


class StoredSide(RerunSide):
    created_at: str = Field(description="When the plan was stored.")


class FreshSide(RerunSide):
    computed_at: str = Field(description="When the rerun was computed.")


class Difference(BaseModel):
    path: str = Field(description="Dotted path of the field, e.g. bends.tip_back_deg.")
    stored: Any = Field(description="The stored value (null if absent).")
    rerun: Any = Field(description="Today's value (null if absent).")
    abs_change: float | None = Field(None, description="|rerun - stored| for numbers.")
    added: bool = Field(
        False,
        description="True for a field the answer gained since the plan was stored (the "
        "stored side lacks it); an added field does not make the answers differ.",
    )


class Tolerance(BaseModel):
    relative: float
    absolute: float


class RerunReport(BaseModel):
    """A plan recomputed with today's model, beside the stored answer."""

    plan_id: str
    kind: str
    stored: StoredSide
    rerun: FreshSide
    same_model: bool = Field(description="True when the model fingerprint is unchanged.")
    identical: bool = Field(
        description="True when no field differs beyond the tolerance (wall-clock timings "
        "and the provenance stamps model_version, model_fingerprint and case_sha256 are not "
        "compared; fields added to the answer since are listed but do not count)."
    )
    exactly_equal: bool = Field(
        description="True when the answers are equal byte for byte "
        "in canonical JSON, wall-clock timings aside."
    )
    differences: list[Difference] = Field(description="Fields that differ (at most 200).")
    tolerance: Tolerance = Field(description="Numbers within this count as equal.")
