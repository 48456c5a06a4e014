"""One JSON error shape for every failure: {"error", "message", "details"}."""

from __future__ import annotations

import logging
import re
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import exc as sa_exc
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from app.db import faults

log = logging.getLogger("loopbend")
EMPTY_BODY_MESSAGE = "the body is empty (or null): send {} for the paper's case"
_NAMED_FIELD = re.compile(r"^([a-z_]+(?:\.[a-z_]+)+) \(")

_BOUND_RULES = {"less_than", "less_than_equal", "greater_than", "greater_than_equal"}
_UNITS = (
    ("_N_per_mm", "N/mm"),
    ("_Nmm2", "N mm^2"),
    ("_Nmm", "N mm"),
    ("_MPa", "MPa"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_mm", "mm"),
    ("_N", "N"),
    ("_s", "s"),
)
"""Name suffix -> unit (units live in the names)."""
_COUNTS = {"steps": "steps", "history_every": "steps", "samples": "samples"}


def unit_of(loc: list[str]) -> str | None:
    """The unit of the field at ``loc``: its name's suffix, or its parent's for a range
    member (``grid.tip_back_deg.stop`` is in deg); None for a plain number."""
    for part in reversed(loc):
        if part in _COUNTS:
            return _COUNTS[part]
        for suffix, unit in _UNITS:
            if part.endswith(suffix):
                return unit
        if part not in ("start", "stop", "step", "low", "high", "value", "sigma", "mean", "sd"):
            return None
    return None


class ErrorDetail(BaseModel):
    """One violated rule."""

    field: str = Field(description="Dotted path of the offending field, e.g. case.wire.height_in.")
    rule: str = Field(description="Machine-readable rule name, e.g. greater_than, extra_forbidden.")
    message: str = Field(description="What is wrong, in words.")


class ErrorResponse(BaseModel):
    """Every 4xx and 5xx answer has this shape."""

    error: str = Field(description="Error code, e.g. validation_error, not_found, timeout.")
    message: str = Field(description="Human-readable summary.")
    details: list[ErrorDetail] = Field(default_factory=list, description="Violated rules.")


class ServiceError(Exception):
    """An error with an HTTP status, an error code and a message."""

    def __init__(
        self,
        status: int,
        code: str,
        message: str,
        details: list[dict] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.details = details or []
        self.headers = headers


def rule_error(
    status: int,
    code: str,
    field: str,
    rule: str,
    message: str,
    *,
    summary: str | None = None,
) -> ServiceError:
    """``status`` ``code`` for one broken rule: one detail (``field``, ``rule``,
    ``message``); the error's message is ``summary``, or the detail's when not given."""
    detail = {"field": field, "rule": rule, "message": message}
    return ServiceError(status, code, summary or message, [detail])


def field_error(
    field: str, rule: str, message: str, code: str = "validation_error"
) -> ServiceError:
    """422 ``code`` for one broken rule: the message ``<field>: <message>``, one detail."""
    return rule_error(422, code, field, rule, message, summary=f"{field}: {message}")


def not_found(noun: str, ident: str) -> ServiceError:
    """404 ``not_found`` for the ``noun`` of id ``ident`` (detail field ``path.<noun>_id``)."""
    return rule_error(404, "not_found", f"path.{noun}_id", "exists", f"no {noun} {ident!r}")


def bad_cursor(exc: Exception) -> ServiceError:
    """422 for a list's ``cursor`` that the list did not make."""
    return rule_error(
        422, "validation_error", "query.cursor", "cursor", str(exc), summary=f"cursor: {exc}"
    )


def error_json(
    status: int,
    code: str,
    message: str,
    details: list[dict] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    body = {"error": code, "message": message, "details": details or []}
    return JSONResponse(status_code=status, content=body, headers=headers)


def validation_details(errors: list[dict[str, Any]]) -> list[dict[str, str]]:
    """Pydantic errors as ErrorDetail dicts naming the field path and the rule."""
    details = []
    for err in errors:
        msg = str(err.get("msg", "invalid value"))
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        # drop "body" and union-member tags (class names such as BendAngles, the tags of
        # schemas.BendInput)
        loc = [str(p) for p in err.get("loc", ()) if p != "body" and not str(p)[:1].isupper()]
        field = ".".join(loc) or "body"
        unit = unit_of(loc) if err.get("type") in _BOUND_RULES else None
        if unit and set(err.get("ctx") or {}) & {"le", "lt", "ge", "gt"}:
            msg = f"{msg} {unit}"
        named = _NAMED_FIELD.match(msg)
        if named:  # a cross-field rule names its first field (relative to the case)
            base = loc[: loc.index("case") + 1] if "case" in loc else []
            field = ".".join([*base, named.group(1)])
        detail = {"field": field, "rule": str(err.get("type")), "message": msg}
        if detail not in details:  # union members repeat the same complaint
            details.append(detail)
    return details


def _summary(details: list[dict[str, str]]) -> str:
    return "; ".join(f"{d['field']}: {d['message']}" for d in details) or "invalid request"


async def _on_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
    raw = list(exc.errors())
    bad_json = [e for e in raw if e.get("type") == "json_invalid"]
    if bad_json:
        where = bad_json[0].get("loc", ("body", "?"))[-1]
        reason = bad_json[0].get("ctx", {}).get("error", "JSON decode error")
        message = f"malformed JSON body at character {where}: {reason}"
        detail = {"field": "body", "rule": "json_invalid", "message": message}
        return error_json(400, "malformed_json", message, [detail])
    unparsed = [
        e
        for e in raw
        if tuple(e.get("loc", ())) == ("body",) and isinstance(e.get("input"), bytes | bytearray)
    ]
    if unparsed:  # a body sent without a JSON content type is never parsed
        sent = request.headers.get("content-type") or "none"
        message = f"the body must be JSON sent with Content-Type: application/json (got {sent})"
        detail = {"field": "header.content-type", "rule": "json_content_type", "message": message}
        return error_json(415, "unsupported_media_type", message, [detail])
    if any(tuple(e.get("loc", ())) == ("body",) and e.get("input") is None for e in raw):
        detail = {"field": "body", "rule": "missing", "message": EMPTY_BODY_MESSAGE}
        return error_json(422, "validation_error", EMPTY_BODY_MESSAGE, [detail])
    details = validation_details(raw)
    return error_json(422, "validation_error", _summary(details), details)


_HTTP_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    413: "payload_too_large",
    415: "unsupported_media_type",
    503: "unavailable",
    504: "timeout",
}


async def _on_http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    code = _HTTP_CODES.get(exc.status_code, "http_error")
    message = str(exc.detail)
    details: list[dict] = []
    if exc.status_code == 404 and message == "Not Found":
        message = f"no route {request.url.path}"
    elif exc.status_code == 405 and message == "Method Not Allowed":
        message = f"method {request.method} is not allowed on {request.url.path}"
    elif exc.status_code == 413:
        details = [{"field": "body", "rule": "max_body_bytes", "message": message}]
    elif exc.status_code == 400 and message == "There was an error parsing the body":
        code = "malformed_json"
        message = "malformed JSON body: it could not be decoded (send UTF-8 JSON)"
        details = [{"field": "body", "rule": "json_invalid", "message": message}]
    headers = getattr(exc, "headers", None)
    if exc.status_code == 405:
        headers = {**(headers or {}), "Allow": _allowed_methods(request)}
    return error_json(exc.status_code, code, message, details, headers=headers)


def _allowed_methods(request: Request) -> str:
    """Every method some route of this path answers (Starlette names only the first
    route's when several share a path, e.g. GET and POST /v1/plans)."""
    allowed = []
    for method in ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"):
        scope = {**request.scope, "method": method}
        if any(route.matches(scope)[0] == Match.FULL for route in request.app.router.routes):
            allowed.append(method)
    return ", ".join(allowed)


async def _on_service(_: Request, exc: ServiceError) -> JSONResponse:
    return error_json(exc.status, exc.code, exc.message, exc.details, exc.headers)


def storage_error(exc: faults.StorageUnavailable, retry_after_s: int) -> JSONResponse:
    """503 ``storage_unavailable``: the cause class as the detail's rule, what to do as
    its message, ``Retry-After``. The database's own words stay in the log."""
    message = f"storage unavailable: {faults.WORDS[exc.cause]}; retry later"
    detail = {"field": "storage", "rule": exc.cause, "message": faults.ADVICE[exc.cause]}
    headers = {"Retry-After": str(retry_after_s)}
    return error_json(503, "storage_unavailable", message, [detail], headers)


def _retry_after_s(request: Request) -> int:
    settings = getattr(request.app.state, "settings", None)
    return int(getattr(settings, "retry_after_s", 1))


async def _on_storage(request: Request, exc: faults.StorageUnavailable) -> JSONResponse:
    return storage_error(exc, _retry_after_s(request))


async def _on_database(request: Request, exc: Exception) -> JSONResponse:
    """A database error that did not come through ``app.storage``: 503 if it is a
    storage failure, else a bug (500)."""
    cause = faults.classify(exc)
    if cause is None:
        return await _on_unexpected(request, exc)
    log.error("database unavailable (%s) on %s: %s", cause, request.url.path, exc)
    return storage_error(faults.StorageUnavailable(cause, str(exc)), _retry_after_s(request))


async def _on_unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s", request.url.path)
    return error_json(500, "internal_error", "internal error; the request was logged")


def install(app: FastAPI) -> None:
    """Register the handlers on ``app``."""
    app.add_exception_handler(RequestValidationError, _on_validation)
    app.add_exception_handler(StarletteHTTPException, _on_http)
    app.add_exception_handler(ServiceError, _on_service)
    app.add_exception_handler(faults.StorageUnavailable, _on_storage)
    app.add_exception_handler(sa_exc.DBAPIError, _on_database)
    app.add_exception_handler(Exception, _on_unexpected)


ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorResponse, "description": "The body is not valid JSON."},
    422: {"model": ErrorResponse, "description": "A field broke a rule; details name it."},
}


def not_found_responses(what: str) -> dict[int | str, dict[str, Any]]:
    """The 404 of a route that reads one of the calling client's ``what`` (a job, a plan)
    by id."""
    return {
        404: {
            "model": ErrorResponse,
            "description": f"No {what} of that id belongs to this client.",
        }
    }


# For routes that take an Idempotency-Key (app.deps.IdempotencyKeyDep).
IDEMPOTENCY_RESPONSES: dict[int | str, dict[str, Any]] = {
    409: {
        "model": ErrorResponse,
        "description": "The Idempotency-Key was used with another body (`idempotency_conflict`).",
    },
}

# For routes that hand work to the solver pool (app.pool.SolverPool.run).
SOLVER_RESPONSES: dict[int | str, dict[str, Any]] = {
    **ERROR_RESPONSES,
    422: {
        "model": ErrorResponse,
        "description": (
            "A field broke a rule (validation_error), a size limit was passed (limit_exceeded: "
            "case.steps, history_every) or the solver found the case physically impossible "
            "(solver_rejected); details name the field and rule."
        ),
    },
    503: {
        "model": ErrorResponse,
        "description": (
            "busy: too many solves in flight, or unavailable: workers starting or a worker "
            "stopped; retry after the Retry-After header's seconds."
        ),
    },
    504: {
        "model": ErrorResponse,
        "description": (
            "timeout: the computation ran past the wall-clock limit (LOOPBEND_REQUEST_TIMEOUT_S)."
        ),
    },
}
