"""Alembic environment: runs on the connection ``app.db.migrate`` hands it."""

from __future__ import annotations

from alembic import context
from sqlalchemy import text

from app.db.models import Base

ADVISORY_LOCK_ID = 7_274_140  # any constant; one migration at a time per PostgreSQL database


def run() -> None:
    connection = context.config.attributes.get("connection")
    if connection is None:
        raise RuntimeError("run migrations through app.db.migrate.upgrade (loopbend db upgrade)")
    context.configure(
        connection=connection,
        target_metadata=Base.metadata,
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )
    with context.begin_transaction():
        if connection.dialect.name == "postgresql":
            connection.execute(text(f"SELECT pg_advisory_xact_lock({ADVISORY_LOCK_ID})"))
        context.run_migrations()


run()
