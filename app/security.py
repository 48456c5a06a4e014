"""Optional API key on every /v1 route, and CORS only for an explicit allow-list.

With ``LOOPBEND_API_KEY`` set, a request to ``/v1`` or below needs
``Authorization: Bearer <key>``; the key is compared in constant time (digests of equal
length through ``hmac.compare_digest``). Health, readiness, metrics and the docs stay
open. Without the variable nothing is checked.
"""

from __future__ import annotations

import hashlib
import hmac

from fastapi import FastAPI
from starlette.middleware.cors import CORSMiddleware
from starlette.types import ASGIApp, Receive, Scope, Send

from app.errors import error_json
from app.settings import Settings

PROTECTED_PREFIX = "/v1"
OPEN_CLIENT = "anonymous"
"""The owner of every record while per-client keys are not configured."""
BEARER_SCHEME = "bearerAuth"


def _digest(value: str) -> bytes:
    return hashlib.sha256(value.encode("utf-8", "surrogateescape")).digest()


def key_matches(presented: str, expected: str) -> bool:
    """Constant-time comparison of two keys."""
    return hmac.compare_digest(_digest(presented), _digest(expected))


def is_protected(path: str) -> bool:
    return path == PROTECTED_PREFIX or path.startswith(PROTECTED_PREFIX + "/")


class ApiKeyMiddleware:
    """401 for a /v1 request without the right bearer token."""

    def __init__(self, app: ASGIApp, api_key: str) -> None:
        self.app = app
        self.api_key = api_key

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not is_protected(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        problem = self._problem(scope)
        if problem is None:
            await self.app(scope, receive, send)
            return
        rule, message = problem
        response = error_json(
            401,
            "unauthorized",
            message,
            [{"field": "header.authorization", "rule": rule, "message": message}],
            headers={"WWW-Authenticate": 'Bearer realm="loopbend"'},
        )
        await response(scope, receive, send)

    def _problem(self, scope: Scope) -> tuple[str, str] | None:
        values = [v for k, v in scope.get("headers", ()) if k == b"authorization"]
        if not values:
            return "missing", "missing API key: send 'Authorization: Bearer <key>'"
        scheme, _, token = values[0].decode("latin-1").strip().partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            return "bearer_scheme", "the Authorization header must be 'Bearer <key>'"
        if not key_matches(token.strip(), self.api_key):
            return "invalid_api_key", "invalid API key"
        return None


def install(app: FastAPI, settings: Settings) -> None:
    """Add the API-key check (if a key is set) and CORS (if origins are listed) to ``app``.

    Call before the request middleware is added, so that it stays the outermost layer.
    """
    if settings.api_key is not None:
        app.add_middleware(ApiKeyMiddleware, api_key=settings.api_key.get_secret_value())
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE", "OPTIONS"],
            allow_headers=["Authorization", "Content-Type", "X-Request-ID", "Idempotency-Key"],
            expose_headers=["X-Request-ID", "Retry-After", "Location"],
            max_age=600,
        )
