"""Queries on plans: store one (with its idempotency key), read one, list newest first."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import and_, or_, select
from sqlalchemy.orm import Session

from app.db import owned
from app.db.ids import decode_cursor, encode_cursor
from app.db.models import IdempotencyKey, Plan


def insert(session: Session, plan: Plan, idempotency: IdempotencyKey | None) -> None:
    """Store ``plan`` and its key in one transaction (IntegrityError if the key exists)."""
    owned.insert(session, plan, idempotency)


def get(session: Session, client: str, plan_id: str) -> Plan | None:
    """The client's plan ``plan_id``; None for another client's or no plan."""
    return owned.get(session, Plan, client, plan_id)


def page(
    session: Session, client: str, *, reference: str | None, limit: int, cursor: str | None
) -> tuple[list[Plan], str | None]:
    """Up to ``limit`` of the client's plans, newest first, after ``cursor``; and the cursor
    of the next page (None at the end). ValueError for a cursor this list did not make."""
    query = select(Plan).where(Plan.client == client)
    if reference is not None:
        query = query.where(Plan.reference == reference)
    if cursor:
        created_at, last_id = decode_cursor(cursor)
        query = query.where(_before(created_at, last_id))
    query = query.order_by(Plan.created_at.desc(), Plan.id.desc()).limit(limit + 1)
    rows = list(session.scalars(query))
    more = len(rows) > limit
    rows = rows[:limit]
    return rows, encode_cursor(rows[-1].created_at, rows[-1].id) if more else None


def _before(created_at: datetime, last_id: str):  # noqa: ANN202 - a SQL expression
    return or_(Plan.created_at < created_at, and_(Plan.created_at == created_at, Plan.id < last_id))
