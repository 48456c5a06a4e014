"""Plans: run a request, store an immutable record of it, read, list and rerun them.

A plan keeps the full request with every default filled in, the full answer (as the
kind's own route answers it), the package version, the model fingerprint, the case's
SHA-256 and two timestamps (request received, record stored). ``reference`` is the
clinic's opaque identifier of the case; it must not hold names or other personal data.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel

from app import __version__, errors
from app.db import plans as db_plans
from app.db.ids import iso, new_id, utcnow
from app.db.models import Plan
from app.services import diff, kinds, provenance
from app.services.idempotency import KeyLocks, Table, body_sha256, first_or_store
from app.services.records import page_of, plan_json, plan_summary, read_owned
from app.settings import Settings
from app.storage import Storage

SCOPE = "plans"
TABLE = Table(SCOPE, db_plans.get, db_plans.insert)


async def create(
    storage: Storage,
    pool: Any,
    settings: Settings,
    locks: KeyLocks,
    *,
    client: str,
    kind: str,
    request: Any,
    reference: str | None,
    idempotency_key: str | None,
) -> tuple[Plan, bool]:
    """Run and store a plan; returns it and True if new (False: the first plan made with
    the same Idempotency-Key and body)."""
    spec, validated, data = await kinds.submitted(
        kind, pool.jobs, request, settings, storage, client
    )
    return await first_or_store(
        storage,
        locks,
        TABLE,
        client=client,
        key=idempotency_key,
        body_sha=body_sha256(kind=kind, request=data, reference=reference),
        make=lambda: _run(pool, spec, validated, data, client, reference),
        ttl_s=settings.idempotency_ttl_s,
    )


async def _run(
    pool: Any,
    spec: kinds.Kind,
    validated: BaseModel,
    data: dict,
    client: str,
    reference: str | None,
) -> Plan:
    """Run the request and make its plan (not stored yet)."""
    requested_at = utcnow()
    response = kinds.shape(spec, await pool.run(spec.name, data))
    return Plan(
        id=new_id("pl"),
        client=client,
        kind=spec.name,
        reference=reference,
        request_json=provenance.compact_json(data),
        response_json=provenance.canonical_json(response),
        package_version=__version__,
        model_version=provenance.model_version(),
        model_fingerprint=provenance.model_fingerprint(),
        case_sha256=kinds.request_case_sha256(validated),
        requested_at=requested_at,
        created_at=utcnow(),
    )


async def read(storage: Storage, client: str, plan_id: str) -> str:
    """The client's plan as JSON text; 404 if it has none of that id."""
    return await read_owned(storage, db_plans.get, client, "plan", plan_id, plan_json)


async def listing(
    storage: Storage, client: str, *, reference: str | None, limit: int, cursor: str | None
) -> dict[str, Any]:
    """A page of the client's plans, newest first, and the next page's cursor."""
    return await page_of(
        storage,
        lambda s: db_plans.page(s, client, reference=reference, limit=limit, cursor=cursor),
        plan_summary,
    )


async def rerun(
    storage: Storage, pool: Any, settings: Settings, client: str, plan_id: str
) -> dict[str, Any]:
    """Recompute a plan's request with today's model; the stored answer, the new one and
    the leaves that differ (nothing is stored)."""
    plan = await storage.call(db_plans.get, client, plan_id)
    if plan is None:
        raise errors.not_found("plan", plan_id)
    spec = kinds.resolve(plan.kind, pool.jobs)
    stored_request = json.loads(plan.request_json)
    validated = kinds.validate(spec, stored_request, settings)
    fresh = kinds.shape(spec, await pool.run(spec.name, validated.model_dump(mode="json")))
    stored = json.loads(plan.response_json)
    changed = diff.differences(stored, fresh)
    same_bytes = provenance.canonical_json(
        diff.strip_volatile(stored)
    ) == provenance.canonical_json(diff.strip_volatile(fresh))
    return {
        "plan_id": plan.id,
        "kind": plan.kind,
        "stored": {
            "package_version": plan.package_version,
            "model_version": plan.model_version,
            "model_fingerprint": plan.model_fingerprint,
            "created_at": iso(plan.created_at),
            "response": stored,
        },
        "rerun": {
            "package_version": __version__,
            "model_version": provenance.model_version(),
            "model_fingerprint": provenance.model_fingerprint(),
            "computed_at": iso(utcnow()),
            "response": fresh,
        },
        "same_model": plan.model_fingerprint == provenance.model_fingerprint(),
        "identical": not diff.changed(changed),
        "exactly_equal": same_bytes,
        "differences": changed,
        "tolerance": {"relative": diff.REL_TOL, "absolute": diff.ABS_TOL},
    }
