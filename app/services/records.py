"""Plans and jobs as JSON: records are assembled from their stored JSON texts (answers in
canonical form, requests in their own key order), so that what was stored is what every
read answers, byte for byte."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from fastapi.responses import Response

from app import errors
from app.db.ids import iso
from app.db.models import Job, Plan


def json_response(text: str, status: int = 200, headers: dict[str, str] | None = None) -> Response:
    """A record's JSON text answered as it is (no re-encoding: byte for byte as stored)."""
    return Response(
        content=text.encode("utf-8"),
        status_code=status,
        headers=headers,
        media_type="application/json",
    )


def _object(fields: dict[str, str]) -> str:
    """A JSON object from already-encoded values, keys sorted (canonical form)."""
    return "{" + ",".join(f"{json.dumps(k)}:{v}" for k, v in sorted(fields.items())) + "}"


def _text(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, allow_nan=False)


def plan_summary(plan: Plan) -> dict[str, Any]:
    """The plan without its request and response (list entries)."""
    return {
        "id": plan.id,
        "kind": plan.kind,
        "reference": plan.reference,
        "client": plan.client,
        "package_version": plan.package_version,
        "model_version": plan.model_version,
        "model_fingerprint": plan.model_fingerprint,
        "case_sha256": plan.case_sha256,
        "requested_at": iso(plan.requested_at),
        "created_at": iso(plan.created_at),
    }


def plan_json(plan: Plan) -> str:
    """The whole plan record as canonical JSON text."""
    fields = {k: _text(v) for k, v in plan_summary(plan).items()}
    fields["request"] = plan.request_json
    fields["response"] = plan.response_json
    return _object(fields)


def job_summary(job: Job) -> dict[str, Any]:
    """The job without its request, result and error (list entries)."""
    return {
        "id": job.id,
        "kind": job.kind,
        "client": job.client,
        "status": job.status,
        "progress": job.progress,
        "attempts": job.attempts,
        "case_sha256": job.case_sha256,
        "package_version": job.package_version,
        "model_version": job.model_version,
        "model_fingerprint": job.model_fingerprint,
        "created_at": iso(job.created_at),
        "started_at": iso(job.started_at) if job.started_at else None,
        "finished_at": iso(job.finished_at) if job.finished_at else None,
        "updated_at": iso(job.updated_at),
    }


def job_json(job: Job) -> str:
    """The job record as canonical JSON text (result or error when finished)."""
    fields = {k: _text(v) for k, v in job_summary(job).items()}
    fields["request"] = job.request_json
    fields["result"] = job.result_json or "null"
    fields["error"] = job.error_json or "null"
    return _object(fields)


async def read_owned(
    storage: Any, get: Callable[..., Any], client: str, noun: str, ident: str, text: Callable
) -> str:
    """The client's record ``ident`` (``get(session, client, ident)``) as ``text(record)``;
    404 naming the ``noun`` if the client has none of that id."""
    record = await storage.call(get, client, ident)
    if record is None:
        raise errors.not_found(noun, ident)
    return text(record)


async def page_of(
    storage: Any, query: Callable[[Any], tuple[list, str | None]], summary: Callable
) -> dict[str, Any]:
    """One page of a list: ``query(session)`` gives the rows and the next cursor; each row
    is answered as ``summary(row)``; 422 for a cursor the list did not make."""
    try:
        rows, next_cursor = await storage.call(query)
    except ValueError as exc:
        raise errors.bad_cursor(exc) from None
    return {"items": [summary(r) for r in rows], "next_cursor": next_cursor}
