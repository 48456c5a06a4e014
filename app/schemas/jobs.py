"""/v1/jobs: computations run in the background, their state, progress and result."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from app.schemas.common import StrictBody
from app.schemas.plans import PlanKind, per_kind


class JobCreate(StrictBody):
    """A computation to run in the background."""

    kind: PlanKind = Field(
        description="Which computation: `request` is the body of POST "
        "/v1/<kind>; 422 `kind_unavailable` for a kind not yet available.",
        examples=["optimise"],
    )
    request: dict[str, Any] = Field(
        default_factory=dict, examples=[{}], description="The body of the kind's own route."
    )


JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class JobError(BaseModel):
    status: int = Field(description="The HTTP status the same request would have answered.")
    error: str
    message: str
    details: list[dict[str, Any]]


class JobSummary(BaseModel):
    """A background job's state and progress, without its request, result or error."""

    id: str
    kind: PlanKind = Field(description="Which computation: POST /v1/<kind>.")
    client: str
    status: JobStatus
    progress: float = Field(
        ge=0, le=1, description="Fraction done (0 to 1), updated while the job runs."
    )
    attempts: int = Field(
        description="Times a server has started the job (a restart or a lost worker runs it again)."
    )
    case_sha256: str
    package_version: str | None = Field(description="Set when it succeeded.")
    model_version: str | None = Field(description="Set when it succeeded.")
    model_fingerprint: str | None = Field(description="Set when it succeeded.")
    created_at: str
    started_at: str | None
    finished_at: str | None
    updated_at: str


class JobRecordBase(JobSummary):
    """A background job: its state, progress and, when finished, its result or error."""

    request: dict[str, Any] = Field(description="The full request, defaults filled in.")
    result: dict[str, Any] | None = Field(description="The answer when succeeded.")
    error: JobError | None = Field(description="Why it failed.")


JobRecord = per_kind(
    JobRecordBase,
    "JobRecord",
    "result",
    True,
    "A background {kind} job: its state, progress and, when it succeeded, the answer of "
    "POST /v1/{kind} (null before, or its error when it failed).",
)
"""A job record, typed by its ``kind``: ``result`` is that kind's answer model or null."""


class JobPage(BaseModel):
    """A page of jobs, newest first."""

    items: list[JobSummary]
    next_cursor: str | None = Field(
        description="Pass as `cursor` for the next page; null at the end."
    )
