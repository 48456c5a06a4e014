"""What plans and jobs have in common as rows: each is stored with its Idempotency-Key
record in one transaction, only the client that owns it can read it, and a client lists
its own newest first, a page at a time."""

from __future__ import annotations

from typing import Any, TypeVar

from sqlalchemy import and_, or_, select
from sqlalchemy.orm import Session

from app.db.ids import decode_cursor, encode_cursor
from app.db.models import IdempotencyKey

T = TypeVar("T")


def insert(session: Session, row: Any, idempotency: IdempotencyKey | None) -> None:
    """Store ``row`` and its key in one transaction (IntegrityError if the key exists)."""
    with session.begin():
        session.add(row)
        if idempotency is not None:
            session.add(idempotency)


def get(session: Session, model: type[T], client: str, row_id: str) -> T | None:
    """The client's row ``row_id`` of ``model``; None for another client's or no row (and
    for an id no row can have: one with a NUL byte, which PostgreSQL text refuses)."""
    if "\x00" in row_id:
        return None
    row = session.get(model, row_id)
    return row if row is not None and row.client == client else None


def page(
    session: Session,
    model: type[T],
    client: str,
    *,
    where: dict[str, Any],
    limit: int,
    cursor: str | None,
) -> tuple[list[T], str | None]:
    """Up to ``limit`` of the client's rows of ``model`` whose columns equal ``where`` (None
    values ignored), newest first, after ``cursor``; and the cursor of the next page (None
    at the end). ValueError for a cursor this list did not make."""
    m: Any = model
    query = select(m).where(m.client == client)
    for column, value in where.items():
        if value is not None:
            query = query.where(getattr(m, column) == value)
    if cursor:
        created_at, last_id = decode_cursor(cursor)
        query = query.where(
            or_(m.created_at < created_at, and_(m.created_at == created_at, m.id < last_id))
        )
    query = query.order_by(m.created_at.desc(), m.id.desc()).limit(limit + 1)
    rows = list(session.scalars(query))
    more = len(rows) > limit
    rows = rows[:limit]
    return rows, encode_cursor(rows[-1].created_at, rows[-1].id) if more else None
