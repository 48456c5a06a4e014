"""/v1/jobs: computations in the background that survive a restart."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Query
from fastapi.responses import Response

from app.deps import (
    ClientDep,
    CursorQuery,
    IdempotencyKeyDep,
    KeyLocksDep,
    PoolDep,
    RunnerDep,
    SettingsDep,
    StorageDep,
    page_limit_query,
    printable_filter_query,
)
from app.errors import ERROR_RESPONSES, IDEMPOTENCY_RESPONSES, ErrorResponse, not_found_responses
from app.schemas.jobs import JobCreate, JobPage, JobRecord, JobStatus
from app.services import background
from app.services.records import job_json, json_response

router = APIRouter(prefix="/v1", tags=["jobs"])

NOT_FOUND = not_found_responses("job")
JobsPerPage = page_limit_query("Jobs")
KindFilter = printable_filter_query(32, "Only jobs of this kind (printable ASCII).")
JOB_EXAMPLES = {
    "optimise": {
        "summary": "Optimal bends for the paper's case, in the background",
        "value": {"kind": "optimise", "request": {}},
    },
    "simulate": {
        "summary": "A long forward run",
        "value": {"kind": "simulate", "request": {"case": {"steps": 20000}, "history_every": 100}},
    },
}


@router.post(
    "/jobs",
    status_code=202,
    response_model=JobRecord,
    responses={
        **IDEMPOTENCY_RESPONSES,
        **ERROR_RESPONSES,
        503: {"model": ErrorResponse, "description": "The solver pool or database is not running."},
    },
    summary="Queue a computation to run in the background",
    description=(
        "Validates `request` as POST /v1/`kind` would and queues it; answers 202 with the "
        "job and `Location: /v1/jobs/{id}`. Jobs run on the solver workers after any waiting "
        "interactive request, at most `LOOPBEND_JOB_CONCURRENCY` at a time, and survive a "
        "restart (a job left running is queued again). With `Idempotency-Key`, a retry with "
        "the same body answers the first job, another body 409."
    ),
)
async def post_job(
    body: Annotated[JobCreate, Body(openapi_examples=JOB_EXAMPLES)],
    storage: StorageDep,
    pool: PoolDep,
    settings: SettingsDep,
    client: ClientDep,
    locks: KeyLocksDep,
    runner: RunnerDep,
    idempotency_key: IdempotencyKeyDep = None,
) -> Response:
    job, _ = await background.submit(
        storage,
        pool.jobs,
        settings,
        locks,
        client=client,
        kind=body.kind,
        request=body.request,
        idempotency_key=idempotency_key,
    )
    if runner is not None:
        runner.wake()
    return json_response(job_json(job), 202, {"Location": f"/v1/jobs/{job.id}"})


@router.get(
    "/jobs",
    response_model=JobPage,
    responses={422: {"model": ErrorResponse, "description": "A bad filter, limit or cursor."}},
    summary="The client's jobs, newest first",
    description=(
        "Jobs of the calling client only, newest first, `limit` at a time (1 to 100, "
        "default 20), optionally only those of one `status` or `kind`. `next_cursor` "
        "fetches the next page; null at the end. Entries leave out the request, result and "
        "error (GET /v1/jobs/{id} has them)."
    ),
)
async def list_jobs(
    storage: StorageDep,
    client: ClientDep,
    status: Annotated[JobStatus | None, Query(description="Only jobs in this state.")] = None,
    kind: KindFilter = None,
    limit: JobsPerPage = 20,
    cursor: CursorQuery = None,
) -> dict:
    return await background.listing(
        storage, client, status=status, kind=kind, limit=limit, cursor=cursor
    )


@router.get(
    "/jobs/{job_id}",
    response_model=JobRecord,
    responses=NOT_FOUND,
    summary="A job's state, progress and result",
    description=(
        "`status` is queued, running, succeeded, failed or cancelled; `progress` runs from "
        "0 to 1 while it runs; `result` is the answer POST /v1/`kind` would give, `error` "
        "the error it would give. Another client's id is 404."
    ),
)
async def get_job(job_id: str, storage: StorageDep, client: ClientDep) -> Response:
    return json_response(await background.read(storage, client, job_id))


@router.delete(
    "/jobs/{job_id}",
    response_model=JobRecord,
    responses=NOT_FOUND,
    summary="Cancel a job",
    description=(
        "A queued or running job becomes `cancelled` (a running one's solver worker is "
        "stopped and replaced); a finished job is answered as it is. Another client's id "
        "is 404."
    ),
)
async def cancel_job(
    job_id: str, storage: StorageDep, client: ClientDep, runner: RunnerDep
) -> Response:
    return json_response(await background.cancel(storage, runner, client, job_id))
