"""``Idempotency-Key`` records: the first record a client made with a key, per route."""

from __future__ import annotations

from sqlalchemy.orm import Session

from app.db.models import IdempotencyKey


def lookup(session: Session, client: str, scope: str, key: str) -> IdempotencyKey | None:
    """The record for (client, scope, key), if any."""
    return session.get(IdempotencyKey, (client, scope, key))


def forget(session: Session, record: IdempotencyKey) -> None:
    """Delete an expired key's record (the plan or job it named stays)."""
    session.delete(record)
    session.commit()
