"""The kinds of work a plan or a background job can hold, found through the job table.

A kind is available when the solver workers' job table has a job of that name and
``app.schemas`` or the kind's own ``app.<kind>_schemas`` has its request model
(``<Kind>Request``; ``<Kind>Response`` shapes the answer as the kind's own route does).
So ``calibrate`` and ``map`` become available the moment their jobs exist; until then a
plan or job of that kind is a 422 ``kind_unavailable``.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from app import limits
from app.errors import ServiceError, validation_details
from app.services.provenance import canonical_json, case_sha256, sha256_hex
from app.settings import Settings

KINDS = ("optimise", "simulate", "calibrate", "map", "sweep")
REQUEST_MODELS = {"sweep": ("app.schemas.sweep", "SweepSpec")}
"""Kinds whose request model is not ``<Kind>Request`` (module, name)."""


@dataclass(frozen=True)
class Kind:
    """A kind of work: its job name, request model and (if any) response model."""

    name: str
    request: type[BaseModel]
    response: type[BaseModel] | None


def _model(kind: str, suffix: str) -> type[BaseModel] | None:
    """``<Kind><suffix>`` from ``app.schemas`` or the kind's own ``app.<kind>_schemas``."""
    name = f"{kind.capitalize()}{suffix}"
    places = [("app.schemas", name), (f"app.schemas.{kind}", name)]
    if suffix == "Request" and kind in REQUEST_MODELS:
        places = [REQUEST_MODELS[kind]]
    for module_name, name in places:
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        if hasattr(module, name):
            return getattr(module, name)
    return None


def available(jobs: Mapping[str, Any]) -> list[str]:
    """The kinds this version can run."""
    return [k for k in KINDS if k in jobs and _model(k, "Request") is not None]


def resolve(kind: str, jobs: Mapping[str, Any]) -> Kind:
    """The kind ``kind``; 422 ``kind_unavailable`` if its job or request model is missing."""
    request = _model(kind, "Request") if kind in KINDS else None
    if kind not in jobs or request is None:
        message = (
            f"kind {kind!r} is not available in this version of the service; "
            f"available: {', '.join(available(jobs))}"
        )
        raise ServiceError(
            422,
            "kind_unavailable",
            message,
            [{"field": "kind", "rule": "kind_available", "message": message}],
        )
    return Kind(kind, request, _model(kind, "Response"))


def validate(kind: Kind, raw: Any, settings: Settings) -> BaseModel:
    """``raw`` as the kind's request (defaults filled in), within the size limits; 422 with
    fields named ``request.<path>`` otherwise."""
    try:
        request = kind.request.model_validate(raw)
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


def _under_request(exc: ServiceError) -> ServiceError:
    """The route's error for a plan's or job's ``request``: every field under ``request.``."""
    details = [
        {**d, "field": f"request.{d['field']}"} if d.get("field") else d for d in exc.details
    ]
    message = "; ".join(f"{d['field']}: {d['message']}" for d in details) or exc.message
    return ServiceError(exc.status, exc.code, message, details, exc.headers)


def shape(kind: Kind, result: dict) -> dict:
    """The answer as the kind's route sends it (through its response model, if any)."""
    if kind.response is None:
        return result
    return kind.response.model_validate(result).model_dump(mode="json")


def request_case_sha256(request: BaseModel) -> str:
    """SHA-256 of the request's case (of the whole request when it has no case)."""
    case = getattr(request, "case", None)
    if case is not None:
        return case_sha256(case)
    return sha256_hex(canonical_json(request.model_dump(mode="json")))
