"""/v1/plans: run a request and keep an immutable record of it; read, list and rerun."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body
from fastapi.responses import Response

from app.deps import (
    ClientDep,
    CursorQuery,
    IdempotencyKeyDep,
    KeyLocksDep,
    PoolDep,
    SettingsDep,
    StorageDep,
    page_limit_query,
    printable_filter_query,
)
from app.errors import IDEMPOTENCY_RESPONSES, SOLVER_RESPONSES, ErrorResponse, not_found_responses
from app.schemas.plans import PlanCreate, PlanPage, PlanRecord, RerunReport
from app.services import plans
from app.services.records import json_response, plan_json

router = APIRouter(prefix="/v1", tags=["plans"])

NOT_FOUND = not_found_responses("plan")
PlansPerPage = page_limit_query("Plans")
ReferenceFilter = printable_filter_query(
    128, "Only plans with this reference (printable ASCII, as stored)."
)
PLAN_EXAMPLES = {
    "optimise": {
        "summary": "Optimal bends for the paper's case, kept under a reference",
        "value": {"kind": "optimise", "request": {}, "reference": "case-2026-0042"},
    },
    "simulate": {
        "summary": "A forward run with the paper's bodily bends",
        "value": {
            "kind": "simulate",
            "request": {
                "bends": {"kind": "angles", "tip_back_deg": 11.5, "toe_in_deg": 9.9},
                "history_every": 100,
            },
        },
    },
}


@router.post(
    "/plans",
    status_code=201,
    response_model=PlanRecord,
    responses={
        200: {
            "model": PlanRecord,
            "description": "A repeated Idempotency-Key with the same "
            "body: the plan first made with it.",
        },
        **IDEMPOTENCY_RESPONSES,
        **SOLVER_RESPONSES,
    },
    summary="Run a request and keep an immutable record of it",
    description=(
        "Runs `request` as POST /v1/`kind` would (same validation, limits and answer) and "
        "stores the full request with every default filled in, the full answer, the "
        "package version, the model fingerprint, the case's SHA-256 and the times. Answers "
        "201 with the record and `Location`. `reference` is the clinic's opaque identifier "
        "(no names or other personal data). With `Idempotency-Key`, a retry with the same "
        "body answers the first record (200), another body 409. A kind not available in "
        "this version answers 422 `kind_unavailable`."
    ),
)
async def post_plan(
    body: Annotated[PlanCreate, Body(openapi_examples=PLAN_EXAMPLES)],
    storage: StorageDep,
    pool: PoolDep,
    settings: SettingsDep,
    client: ClientDep,
    locks: KeyLocksDep,
    idempotency_key: IdempotencyKeyDep = None,
) -> Response:
    plan, created = await plans.create(
        storage,
        pool,
        settings,
        locks,
        client=client,
        kind=body.kind,
        request=body.request,
        reference=body.reference,
        idempotency_key=idempotency_key,
    )
    return json_response(
        plan_json(plan), 201 if created else 200, {"Location": f"/v1/plans/{plan.id}"}
    )


@router.get(
    "/plans",
    response_model=PlanPage,
    responses={422: {"model": ErrorResponse, "description": "A bad limit or cursor."}},
    summary="The client's plans, newest first",
    description=(
        "Plans of the calling client only, newest first, `limit` at a time (1 to 100, "
        "default 20), optionally only those with `reference`. `next_cursor` fetches the "
        "next page; null at the end. Entries leave out the request and answer."
    ),
)
async def list_plans(
    storage: StorageDep,
    client: ClientDep,
    reference: ReferenceFilter = None,
    limit: PlansPerPage = 20,
    cursor: CursorQuery = None,
) -> dict:
    return await plans.listing(storage, client, reference=reference, limit=limit, cursor=cursor)


@router.get(
    "/plans/{plan_id}",
    response_model=PlanRecord,
    responses=NOT_FOUND,
    summary="One stored plan",
    description="The plan exactly as stored (canonical JSON); another client's id is 404.",
)
async def get_plan(plan_id: str, storage: StorageDep, client: ClientDep) -> Response:
    return json_response(await plans.read(storage, client, plan_id))


@router.post(
    "/plans/{plan_id}/rerun",
    response_model=RerunReport,
    responses={**NOT_FOUND, **SOLVER_RESPONSES},
    summary="Recompute a plan with today's model and compare",
    description=(
        "Runs the stored request again with the model this server runs now and answers the "
        "stored and the new answer side by side with the fields that differ (numbers within "
        "1e-9 relative count as equal; wall-clock timings are not compared). The plan itself "
        "never changes. Another client's id is 404."
    ),
)
async def rerun_plan(
    plan_id: str, storage: StorageDep, pool: PoolDep, settings: SettingsDep, client: ClientDep
) -> dict:
    return await plans.rerun(storage, pool, settings, client, plan_id)
