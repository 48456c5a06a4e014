"""API keys per client on every /v1 route, and CORS only for an explicit allow-list.

Keys come from three places: ``LOOPBEND_API_KEY`` (one key, client ``default``),
``LOOPBEND_API_KEYS`` (JSON: client name to the SHA-256 of its key) and the database's
``api_keys`` table (``loopbend keys add NAME``; re-read every few seconds). With any key
configured, a request to ``/v1`` or below needs ``Authorization: Bearer <key>``; the
SHA-256 of the presented key is compared with every client's in constant time
(``hmac.compare_digest``, no early exit). The matching client's name is the request's
``client`` (``request.state.client``): plans and jobs belong to it. With no key at all
nothing is checked and every request is client ``anonymous``. Health, readiness, metrics
and the docs stay open.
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
BEARER_SCHEME = "bearerAuth"
SINGLE_KEY_CLIENT = "default"
OPEN_CLIENT = "anonymous"


def _digest(value: str) -> bytes:
    return hashlib.sha256(value.encode("utf-8", "surrogateescape")).digest()


def key_sha256(key: str) -> str:
    """The SHA-256 (hex) of a key, as LOOPBEND_API_KEYS and the api_keys table hold it."""
    return _digest(key).hex()


def key_matches(presented: str, expected: str) -> bool:
    """Constant-time comparison of two keys."""
    return hmac.compare_digest(_digest(presented), _digest(expected))


def is_protected(path: str) -> bool:
    return path == PROTECTED_PREFIX or path.startswith(PROTECTED_PREFIX + "/")


class KeyRing:
    """Client name -> SHA-256 digest of its key, from the settings and the database."""

    def __init__(self, settings: Settings) -> None:
        fixed: dict[str, bytes] = {name: bytes.fromhex(h) for name, h in settings.api_keys.items()}
        if settings.api_key is not None:
            fixed[SINGLE_KEY_CLIENT] = _digest(settings.api_key.get_secret_value())
        self._fixed = fixed
        self._stored: dict[str, bytes] = {}

    @property
    def enabled(self) -> bool:
        return bool(self._fixed or self._stored)

    def set_stored(self, hashes: dict[str, str]) -> None:
        """Replace the keys read from the database (client -> hex SHA-256)."""
        self._stored = {name: bytes.fromhex(h) for name, h in hashes.items()}

    def client_for(self, presented: str) -> str | None:
        """The client whose key this is, or None; every entry is compared."""
        digest = _digest(presented)
        found = None
        for name, expected in (*self._stored.items(), *self._fixed.items()):
            if hmac.compare_digest(digest, expected):
                found = name
        return found


class ApiKeyMiddleware:
    """401 for a /v1 request without a known bearer token; names the client otherwise."""

    def __init__(self, app: ASGIApp, keyring: KeyRing) -> None:
        self.app = app
        self.keyring = keyring

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        if not self.keyring.enabled:
            state["client"] = OPEN_CLIENT
            await self.app(scope, receive, send)
            return
        if not is_protected(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        client, problem = self._check(scope)
        if problem is None:
            state["client"] = client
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

    def _check(self, scope: Scope) -> tuple[str | None, tuple[str, str] | None]:
        values = [v for k, v in scope.get("headers", ()) if k == b"authorization"]
        if not values:
            return None, ("missing", "missing API key: send 'Authorization: Bearer <key>'")
        scheme, _, token = values[0].decode("latin-1").strip().partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            return None, ("bearer_scheme", "the Authorization header must be 'Bearer <key>'")
        client = self.keyring.client_for(token.strip())
        if client is None:
            return None, ("invalid_api_key", "invalid API key")
        return client, None


def install(app: FastAPI, settings: Settings) -> KeyRing:
    """Add the API-key check and CORS (if origins are listed) to ``app``; returns the key
    ring the lifespan fills from the database.

    Call before the request middleware is added, so that it stays the outermost layer.
    """
    keyring = KeyRing(settings)
    app.state.keyring = keyring
    app.add_middleware(ApiKeyMiddleware, keyring=keyring)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE", "OPTIONS"],
            allow_headers=["Authorization", "Content-Type", "X-Request-ID", "Idempotency-Key"],
            expose_headers=["X-Request-ID", "Retry-After", "Location"],
            max_age=600,
        )
    return keyring
