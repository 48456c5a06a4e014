"""ASGI middleware: request id, one structured log line and metrics per request, body limit.

``RequestContextMiddleware`` is the outermost layer: it gives every request an id (the
client's ``X-Request-ID`` when it is sane, else a new one), echoes it in the response,
turns any exception that escapes the app into the JSON 500 (the traceback goes to the
log, never to the client), and logs one JSON line per request: id, method, route, path,
status, duration_ms. Log formatting lives in ``app.logs``.

``BodyLimitMiddleware`` answers 413 for a body over the limit: at once when
``Content-Length`` says so, otherwise by counting the bytes as they arrive (chunked
bodies too).
"""

from __future__ import annotations

import logging
import re
import time
import uuid
from typing import Any

from starlette.exceptions import HTTPException
from starlette.routing import Match, Mount, Route
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app import metrics
from app.errors import error_json
from app.logs import request_id_var

access_log = logging.getLogger("loopbend.access")
log = logging.getLogger("loopbend")

_SANE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")


# --------------------------------------------------------------------------- request context


def route_template(scope: Scope, initial: Scope | None = None) -> str:
    """The matched route's path template (a bounded label), e.g. /v1/beam.

    A request answered before routing (401, 413) is labelled with the documented path it
    addressed; the app's routes outside the API document keep theirs (/openapi.json,
    /static-docs/{path} for the docs' files); only a path no route serves is
    ``<unmatched>``. ``initial`` is the scope as it arrived (routing into a mount rewrites
    its ``root_path``).
    """
    route = scope.get("route")
    if route is not None and getattr(route, "path", None):
        return route.path
    probe = initial or scope
    path = probe.get("path", "")
    app = scope.get("app")
    for template, pattern in _documented_paths(app):
        if pattern.fullmatch(path):
            return template
    for candidate in getattr(getattr(app, "router", None), "routes", ()):
        if isinstance(candidate, Route | Mount) and candidate.matches(probe)[0] == Match.FULL:
            return f"{candidate.path}/{{path}}" if isinstance(candidate, Mount) else candidate.path
    return "<unmatched>"


_PATHS_ATTR = "_loopbend_documented_paths"


def _documented_paths(app: Any) -> list[tuple[str, re.Pattern[str]]]:
    if app is None or not hasattr(app, "openapi"):
        return []
    cached = getattr(app.state, _PATHS_ATTR, None)
    if cached is None:
        try:
            templates = list(app.openapi().get("paths", {}))
        except Exception:  # noqa: BLE001 - a label lookup must never fail a request
            templates = []
        cached = [
            (t, re.compile(re.sub(r"\\{[^/]+?\\}", "[^/]+", re.escape(t)))) for t in templates
        ]
        setattr(app.state, _PATHS_ATTR, cached)
    return cached


class RequestContextMiddleware:
    """Request id, access log line, metrics and the last-resort JSON 500."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        initial = dict(scope)  # before routing rewrites it
        supplied = _header(scope, b"x-request-id")
        rid = supplied if supplied and _SANE_ID.match(supplied) else uuid.uuid4().hex
        rid_token = request_id_var.set(rid)
        status = 500
        response_started = False

        async def send_with_id(message: Message) -> None:
            nonlocal status, response_started
            if message["type"] == "http.response.start":
                response_started = True
                status = message["status"]
                headers = list(message.get("headers", []))
                headers.append((b"x-request-id", rid.encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except Exception:
            log.exception("unhandled error on %s %s", scope.get("method"), scope.get("path"))
            if not response_started:
                response = error_json(
                    500, "internal_error", "internal error; the request was logged"
                )
                await response(scope, receive, send_with_id)
        finally:
            duration = time.perf_counter() - started
            method = scope.get("method", "")
            route = route_template(scope, initial)
            metrics.observe_request(method, route, status, duration)
            client = scope.get("client")
            access_log.info(
                "request",
                extra={
                    "request_id": rid,
                    "method": method,
                    "route": route,
                    "path": scope.get("path", ""),
                    "status": status,
                    "duration_ms": round(duration * 1000.0, 3),
                    "client": client[0] if client else None,
                },
            )
            request_id_var.reset(rid_token)


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value.decode("latin-1")
    return None


# --------------------------------------------------------------------------- body limit


class BodyTooLarge(HTTPException):
    """Raised from ``receive`` when the body passes the limit (FastAPI re-raises it)."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body is larger than the limit of {limit} bytes")


class BodyLimitMiddleware:
    """413 for bodies over ``max_bytes``, by Content-Length or by counting chunks."""

    def __init__(
        self, app: ASGIApp, max_bytes: int, by_path: dict[str, tuple[int, str]] | None = None
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.by_path = by_path or {}
        """Routes with their own limit: path -> (bytes, rule named in the 413)."""

    def _too_large(self, limit: int | None = None, rule: str = "max_body_bytes") -> Any:
        limit = self.max_bytes if limit is None else limit
        message = f"request body is larger than the limit of {limit} bytes"
        detail = {"field": "body", "rule": rule, "message": message}
        return error_json(
            413, "payload_too_large", message, [detail], headers={"Connection": "close"}
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit, rule = self.by_path.get(scope.get("path", ""), (self.max_bytes, "max_body_bytes"))
        length = _header(scope, b"content-length")
        if length is not None and length.strip().isdigit() and int(length) > limit:
            await self._too_large(limit, rule)(scope, receive, send)
            return
        received = 0
        response_started = False

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def watching_send(message: Message) -> None:
            nonlocal response_started
            if message["type"] == "http.response.start":
                response_started = True
            await send(message)

        try:
            await self.app(scope, counting_receive, watching_send)
        except BodyTooLarge:
            if response_started:
                raise
            await self._too_large(limit, rule)(scope, receive, send)
