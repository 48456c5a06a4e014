"""What plans and jobs have in common as rows: each is stored with its Idempotency-Key
record in one transaction, and only the client that owns it can read it."""

from __future__ import annotations

from typing import Any, TypeVar

from sqlalchemy.orm import Session

from app.db.models import IdempotencyKey

T = TypeVar("T")


def insert(session: Session, row: Any, idempotency: IdempotencyKey | None) -> None:
    """Store ``row`` and its key in one transaction (IntegrityError if the key exists)."""
    with session.begin():
        session.add(row)
        if idempotency is not None:
            session.add(idempotency)


def get(session: Session, model: type[T], client: str, row_id: str) -> T | None:
    """The client's row ``row_id`` of ``model``; None for another client's or no row."""
    row = session.get(model, row_id)
    return row if row is not None and row.client == client else None
