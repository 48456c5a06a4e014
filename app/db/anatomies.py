"""Queries on anatomies: store one, read one (only the client's own)."""

from __future__ import annotations

from sqlalchemy.orm import Session

from app.db import owned
from app.db.models import Anatomy


def insert(session: Session, anatomy: Anatomy) -> None:
    """Store ``anatomy``."""
    owned.insert(session, anatomy, None)


def get(session: Session, client: str, anatomy_id: str) -> Anatomy | None:
    """The client's anatomy ``anatomy_id``; None for another client's or none."""
    return owned.get(session, Anatomy, client, anatomy_id)
