"""Alembic migration environment and scripts (run by ``app.db.migrate``)."""
