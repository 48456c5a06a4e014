"""Queries on plans: store one (with its idempotency key), read one, list newest first."""

from __future__ import annotations

from sqlalchemy.orm import Session

from app.db import owned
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
    """Up to ``limit`` of the client's plans (only those with ``reference``, if given),
    newest first, after ``cursor``; and the next page's cursor (``owned.page``)."""
    return owned.page(
        session, Plan, client, where={"reference": reference}, limit=limit, cursor=cursor
    )
