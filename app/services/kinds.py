"""The kinds of work a plan or a background job can hold: the plannable entries of
``app.registry`` whose job the solver workers' table has.

A kind whose job is missing from the table (a service started with its own jobs) is a 422
``kind_unavailable`` for a plan or job of that kind.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from app import limits, registry
from app.errors import ServiceError, rule_error, validation_details
from app.services import anatomy
from app.services.provenance import canonical_json, case_sha256, sha256_hex
from app.settings import Settings
from app.storage import Storage

KINDS = registry.PLAN_KINDS
Kind = registry.Kind
"""A kind of work: its job name, request model and (if any) response model."""


def available(jobs: Mapping[str, Any]) -> list[str]:
    """The kinds this version can run."""
    return [k for k in KINDS if k in jobs]


def resolve(kind: str, jobs: Mapping[str, Any]) -> Kind:
    """The kind ``kind``; 422 ``kind_unavailable`` if it is not plannable or its job is
    missing."""
    if kind not in KINDS or kind not in jobs:
        message = (
            f"kind {kind!r} is not available in this version of the service; "
            f"available: {', '.join(available(jobs))}"
        )
        raise rule_error(422, "kind_unavailable", "kind", "kind_available", message)
    return registry.BY_NAME[kind]


def validate(kind: Kind, raw: Any, settings: Settings) -> BaseModel:
    """``raw`` as the kind's request (defaults filled in), within the size limits; 422 with
    fields named ``request.<path>`` otherwise."""
    try:
        request = kind.request_model().model_validate(raw)
    except ValidationError as exc:
        errors = [{**e, "loc": ("request", *e.get("loc", ()))} for e in exc.errors()]
        details = validation_details(errors)
        summary = "; ".join(f"{d['field']}: {d['message']}" for d in details)
        raise ServiceError(422, "validation_error", summary, details) from None
    try:
        limits.check_body(kind.name, request, settings)
    except ServiceError as exc:
        raise _under_request(exc) from None
    return request


async def submitted(
    kind: str,
    jobs: Mapping[str, Any],
    raw: Any,
    settings: Settings,
    storage: Storage,
    client: str,
) -> tuple[Kind, BaseModel, dict]:
    """A plan's or job's request: the kind (:func:`resolve`), the request validated within
    the limits (:func:`validate`) with its anatomy ids resolved for ``client``, and that
    request as JSON."""
    spec = resolve(kind, jobs)
    validated = await anatomy.resolve(
        validate(spec, raw, settings), storage, client, prefix="request"
    )
    return spec, validated, validated.model_dump(mode="json")


def _under_request(exc: ServiceError) -> ServiceError:
    """The route's error for a plan's or job's ``request``: every field under ``request.``."""
    details = [
        {**d, "field": f"request.{d['field']}"} if d.get("field") else d for d in exc.details
    ]
    message = "; ".join(f"{d['field']}: {d['message']}" for d in details) or exc.message
    return ServiceError(exc.status, exc.code, message, details, exc.headers)


def shape(kind: Kind, result: dict) -> dict:
    """The answer as the kind's route sends it (through its response model, if any)."""
    response = kind.response_model()
    if response is None:
        return result
    return response.model_validate(result).model_dump(mode="json")


def request_case_sha256(request: BaseModel) -> str:
    """SHA-256 of the request's case (of the whole request when it has no case)."""
    case = getattr(request, "case", None)
    if case is not None:
        return case_sha256(case)
    return sha256_hex(canonical_json(request.model_dump(mode="json")))
