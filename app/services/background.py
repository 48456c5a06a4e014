"""Background jobs: submit (202), read (status, progress, result or error), cancel.

The request is validated when it is submitted (a bad one is a 422 then, never a failed
job); ``app.services.runner.JobRunner`` runs queued jobs on the solver pool.
"""

from __future__ import annotations

from typing import Any

from app import errors
from app.db import jobs as db_jobs
from app.db.ids import new_id, utcnow
from app.db.models import Job
from app.services import kinds, provenance
from app.services.idempotency import KeyLocks, Table, body_sha256, first_or_store
from app.services.records import job_json, job_summary, page_of, read_owned
from app.settings import Settings
from app.storage import Storage

SCOPE = "jobs"
TABLE = Table(SCOPE, db_jobs.get, db_jobs.insert)


async def submit(
    storage: Storage,
    jobs_table: Any,
    settings: Settings,
    locks: KeyLocks,
    *,
    client: str,
    kind: str,
    request: Any,
    idempotency_key: str | None,
) -> tuple[Job, bool]:
    """Queue a job; returns it and True if new (False: the first job made with the key)."""
    _, validated, data = await kinds.submitted(kind, jobs_table, request, settings, storage, client)
    now = utcnow()
    job = Job(
        id=new_id("jb"),
        client=client,
        kind=kind,
        request_json=provenance.compact_json(data),
        case_sha256=kinds.request_case_sha256(validated),
        status=db_jobs.QUEUED,
        progress=0.0,
        attempts=0,
        created_at=now,
        updated_at=now,
    )

    async def queued() -> Job:
        return job

    return await first_or_store(
        storage,
        locks,
        TABLE,
        client=client,
        key=idempotency_key,
        body_sha=body_sha256(kind=kind, request=data),
        make=queued,
        created_at=now,
        ttl_s=settings.idempotency_ttl_s,
    )


async def read(storage: Storage, client: str, job_id: str) -> str:
    """The client's job as JSON text; 404 if it has none of that id."""
    return await read_owned(storage, db_jobs.get, client, "job", job_id, job_json)


async def listing(
    storage: Storage,
    client: str,
    *,
    status: str | None,
    kind: str | None,
    limit: int,
    cursor: str | None,
) -> dict[str, Any]:
    """A page of the client's jobs, newest first, and the next page's cursor."""
    return await page_of(
        storage,
        lambda s: db_jobs.page(s, client, status=status, kind=kind, limit=limit, cursor=cursor),
        job_summary,
    )


async def cancel(storage: Storage, runner: Any, client: str, job_id: str) -> str:
    """Cancel a queued or running job (a running one's worker is stopped); a finished job
    is left as it is. Answers the job."""
    job = await storage.call(db_jobs.cancel, client, job_id)
    if job is None:
        raise errors.not_found("job", job_id)
    if runner is not None and job.status == db_jobs.CANCELLED:
        runner.stop_local(job.id)
    return job_json(job)
