"""Queries on API-key hashes (``loopbend keys``); the keys themselves are never stored."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.db.ids import utcnow
from app.db.models import ApiKey


def add(session: Session, client: str, key_sha256: str) -> None:
    """Store a client's key hash (IntegrityError if the client already has one)."""
    with session.begin():
        session.add(ApiKey(client=client, key_sha256=key_sha256, created_at=utcnow()))


def remove(session: Session, client: str) -> bool:
    with session.begin():
        return session.execute(delete(ApiKey).where(ApiKey.client == client)).rowcount == 1


def all_hashes(session: Session) -> dict[str, str]:
    """client name -> SHA-256 (hex) of its key."""
    with session.begin():
        return {key.client: key.key_sha256 for key in session.scalars(select(ApiKey))}


def listing(session: Session) -> list[tuple[str, datetime]]:
    """(client, created_at) of every stored key, by name."""
    with session.begin():
        rows = session.execute(select(ApiKey.client, ApiKey.created_at).order_by(ApiKey.client))
        return [(row.client, row.created_at) for row in rows]
