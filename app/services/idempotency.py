"""``Idempotency-Key``: one record per (client, route, key); a repeat answers the first.

Within one server process, requests with the same key wait for each other
(``KeyLocks``), so a burst of retries computes once; across processes the key's primary
key in the database decides, and the loser answers the winner's record.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import AsyncIterator, Awaitable, Callable, Hashable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from datetime import datetime
from typing import Any, TypeVar

from sqlalchemy.exc import IntegrityError

from app.db import idempotency as db_idempotency
from app.db.ids import utcnow
from app.db.models import IdempotencyKey
from app.errors import ServiceError, rule_error
from app.services.provenance import compact_json, sha256_hex
from app.storage import Storage

T = TypeVar("T")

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
    return rule_error(409, "idempotency_conflict", "header.idempotency-key", "same_body", message)


def replay(
    session: Any,
    client: str,
    scope: str,
    key: str,
    body_sha: str,
    get: Callable[[Any, str, str], T | None],
    ttl_s: float | None = None,
) -> T | None:
    """The record first made with ``key`` in ``scope`` (409 if for another body), None if
    none was or the key is older than ``ttl_s`` (its record is then forgotten, so the key
    starts afresh); ``get(session, client, id)`` reads it."""
    record = db_idempotency.lookup(session, client, scope, key)
    if record is None:
        return None
    if ttl_s is not None and (utcnow() - record.created_at).total_seconds() > ttl_s:
        db_idempotency.forget(session, record)
        return None
    if record.request_sha256 != body_sha:
        raise conflict(key)
    target = get(session, client, record.target_id)
    assert target is not None, "an idempotency key always names a stored record"
    return target


@dataclass(frozen=True)
class Table:
    """Where a route keeps its records: the key ``scope`` (the route), how to read one
    (``get(session, client, id)``) and how to store one with its key record."""

    scope: str
    get: Callable[[Any, str, str], Any]
    insert: Callable[[Any, Any, IdempotencyKey | None], None]


async def first_or_store(
    storage: Storage,
    locks: KeyLocks,
    table: Table,
    *,
    client: str,
    key: str | None,
    body_sha: str,
    make: Callable[[], Awaitable[T]],
    created_at: datetime | None = None,
    ttl_s: float | None = None,
) -> tuple[T, bool]:
    """The record ``make()`` answers, stored by ``table.insert(session, record,
    key_record)``; returns it and True. With an Idempotency-Key ``key`` the record first
    made with it in ``table.scope`` (read by ``table.get``) is answered instead, and False,
    if there is one (409 if it was made for another body); the key's record is dated
    ``created_at`` (default: now, before ``make`` runs). A key older than ``ttl_s`` counts
    as new."""
    scope, get, insert = table.scope, table.get, table.insert
    if key is None:
        record = await make()
        await storage.call(insert, record, None)
        return record, True
    async with locks.hold((client, scope, key)):
        first = await storage.call(replay, client, scope, key, body_sha, get, ttl_s)
        if first is not None:
            return first, False
        key_created_at = created_at or utcnow()
        record = await make()
        key_record = IdempotencyKey(
            client=client,
            scope=scope,
            key=key,
            request_sha256=body_sha,
            target_id=record.id,
            created_at=key_created_at,
        )
        try:
            await storage.call(insert, record, key_record)
        except IntegrityError:
            # another server process stored a record for this key first: answer that one
            first = await storage.call(replay, client, scope, key, body_sha, get)
            if first is None:
                raise
            return first, False
    return record, True
