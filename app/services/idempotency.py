"""``Idempotency-Key``: one record per (client, route, key); a repeat answers the first.

Within one server process, requests with the same key wait for each other
(``KeyLocks``), so a burst of retries computes once; across processes the key's primary
key in the database decides, and the loser answers the winner's record.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import AsyncIterator, Hashable
from contextlib import asynccontextmanager

from app.errors import ServiceError
from app.services.provenance import compact_json, sha256_hex

HEADER = "Idempotency-Key"


class KeyLocks:
    """An asyncio lock per key, dropped when nobody holds or waits for it."""

    def __init__(self) -> None:
        self._locks: dict[Hashable, asyncio.Lock] = {}
        self._users: Counter[Hashable] = Counter()

    @asynccontextmanager
    async def hold(self, key: Hashable) -> AsyncIterator[None]:
        lock = self._locks.setdefault(key, asyncio.Lock())
        self._users[key] += 1
        try:
            async with lock:
                yield
        finally:
            self._users[key] -= 1
            if not self._users[key]:
                del self._users[key]
                self._locks.pop(key, None)


def body_sha256(**parts: object) -> str:
    """SHA-256 of the request's meaning (defaults filled in, key order kept), to tell a
    retry from misuse."""
    return sha256_hex(compact_json(parts))


def conflict(key: str) -> ServiceError:
    message = (
        f"the Idempotency-Key {key!r} was already used with a different request "
        "body; use a new key for a new request"
    )
    return ServiceError(
        409,
        "idempotency_conflict",
        message,
        [{"field": "header.idempotency-key", "rule": "same_body", "message": message}],
    )
