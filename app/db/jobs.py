"""Queries on jobs: submit, read, cancel, and the runner's claim / progress / finish.

A runner claims a queued job by setting it ``running`` with its own name and a lease;
it renews the lease while the job runs. Every state change after the claim names the
runner in its WHERE clause, so a job cancelled (or re-queued) meanwhile is never
overwritten by a late result.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterable
from datetime import datetime, timedelta

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.db import owned
from app.db.ids import utcnow
from app.db.models import IdempotencyKey, Job

QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED = (
    "queued",
    "running",
    "succeeded",
    "failed",
    "cancelled",
)
FINISHED = (SUCCEEDED, FAILED, CANCELLED)


def insert(session: Session, job: Job, idempotency: IdempotencyKey | None) -> None:
    """Store a new job and its key in one transaction (IntegrityError if the key exists)."""
    owned.insert(session, job, idempotency)


def get(session: Session, client: str, job_id: str) -> Job | None:
    """The client's job ``job_id``; None for another client's or no job."""
    return owned.get(session, Job, client, job_id)


def page(
    session: Session,
    client: str,
    *,
    status: str | None,
    kind: str | None,
    limit: int,
    cursor: str | None,
) -> tuple[list[Job], str | None]:
    """Up to ``limit`` of the client's jobs (only those of ``status`` and ``kind``, if
    given), newest first, after ``cursor``; and the next page's cursor (``owned.page``)."""
    return owned.page(
        session, Job, client, where={"status": status, "kind": kind}, limit=limit, cursor=cursor
    )


def cancel(session: Session, client: str, job_id: str) -> Job | None:
    """Mark the client's job cancelled unless it has finished; return it (None: no such)."""
    if "\x00" in job_id:  # no job has one; PostgreSQL text refuses it
        return None
    now = utcnow()
    with session.begin():
        session.execute(
            update(Job)
            .where(Job.id == job_id, Job.client == client, Job.status.in_((QUEUED, RUNNING)))
            .values(
                status=CANCELLED, finished_at=now, updated_at=now, runner=None, lease_until=None
            )
        )
    session.expire_all()
    return get(session, client, job_id)


def claim(session: Session, runner: str, lease_s: float, limit: int) -> list[Job]:
    """Take up to ``limit`` queued jobs, oldest first, for ``runner``."""
    if limit <= 0:
        return []
    candidates = list(
        session.scalars(
            select(Job.id).where(Job.status == QUEUED).order_by(Job.created_at, Job.id).limit(limit)
        )
    )
    session.rollback()
    taken: list[str] = []
    for job_id in candidates:
        now = utcnow()
        with session.begin():
            result = session.execute(
                update(Job)
                .where(Job.id == job_id, Job.status == QUEUED)
                .values(
                    status=RUNNING,
                    runner=runner,
                    lease_until=now + timedelta(seconds=lease_s),
                    started_at=now,
                    updated_at=now,
                    attempts=Job.attempts + 1,
                )
            )
        if result.rowcount == 1:
            taken.append(job_id)
    if not taken:
        return []
    session.expire_all()
    return list(session.scalars(select(Job).where(Job.id.in_(taken)).order_by(Job.created_at)))


def renew(session: Session, runner: str, job_ids: Iterable[str], lease_s: float) -> set[str]:
    """Extend the runner's lease on ``job_ids``; return those it still holds (the others
    were cancelled or taken over)."""
    ids = list(job_ids)
    if not ids:
        return set()
    now = utcnow()
    with session.begin():
        session.execute(
            update(Job)
            .where(Job.id.in_(ids), Job.runner == runner, Job.status == RUNNING)
            .values(lease_until=now + timedelta(seconds=lease_s), updated_at=now)
        )
        held = session.scalars(
            select(Job.id).where(Job.id.in_(ids), Job.runner == runner, Job.status == RUNNING)
        )
        return set(held)


def set_progress(session: Session, runner: str, job_id: str, progress: float) -> None:
    with session.begin():
        session.execute(
            update(Job)
            .where(Job.id == job_id, Job.runner == runner, Job.status == RUNNING)
            .values(progress=progress, updated_at=utcnow())
        )


def finish(
    session: Session,
    runner: str,
    job_id: str,
    status: str,
    *,
    result_json: str | None = None,
    error_json: str | None = None,
    package_version: str | None = None,
    model_version: str | None = None,
    model_fingerprint: str | None = None,
) -> bool:
    """Record the outcome of a job the runner holds; False if it no longer holds it."""
    now = utcnow()
    values = dict(
        status=status,
        result_json=result_json,
        error_json=error_json,
        finished_at=now,
        updated_at=now,
        runner=None,
        lease_until=None,
        package_version=package_version,
        model_version=model_version,
        model_fingerprint=model_fingerprint,
    )
    if status == SUCCEEDED:
        values["progress"] = 1.0
    with session.begin():
        result = session.execute(
            update(Job)
            .where(Job.id == job_id, Job.runner == runner, Job.status == RUNNING)
            .values(**values)
        )
    return result.rowcount == 1


def requeue(session: Session, job_ids: Iterable[str], runner: str | None = None) -> int:
    """Put running jobs back in the queue (held by ``runner``, if given)."""
    ids = list(job_ids)
    if not ids:
        return 0
    query = update(Job).where(Job.id.in_(ids), Job.status == RUNNING)
    if runner is not None:
        query = query.where(Job.runner == runner)
    with session.begin():
        result = session.execute(
            query.values(
                status=QUEUED, runner=None, lease_until=None, progress=0.0, updated_at=utcnow()
            )
        )
    return result.rowcount


def runner_name() -> str:
    """This process's name as a runner: host, pid and a random tag (pids are reused)."""
    return f"{socket.gethostname()}:{os.getpid()}:{os.urandom(4).hex()}"


def _runner_is_gone(runner: str | None, now: datetime, lease_until: datetime | None) -> bool:
    if lease_until is None or lease_until < now:
        return True
    host, _, rest = (runner or "").partition(":")
    pid_text = rest.partition(":")[0]
    if host != socket.gethostname() or not pid_text.isdigit():
        return False  # another machine's runner with a live lease
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def requeue_orphans(session: Session, me: str) -> list[str]:
    """Re-queue running jobs whose runner is gone: its lease ran out, or it was a process
    of this machine that no longer exists (a crash). Returns their ids."""
    now = utcnow()
    rows = session.execute(
        select(Job.id, Job.runner, Job.lease_until).where(Job.status == RUNNING)
    ).all()
    session.rollback()
    orphans = [
        row.id
        for row in rows
        if row.runner != me and _runner_is_gone(row.runner, now, row.lease_until)
    ]
    for job_id in orphans:
        requeue(session, [job_id])
    return orphans
