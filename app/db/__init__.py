"""Storage: plans, jobs, idempotency keys and API-key hashes in SQLite or PostgreSQL.

SQLAlchemy 2 models (``models``), the engine for the configured database (``engine``),
Alembic migrations run at start or by ``loopbend db upgrade`` (``migrate``), and one
module of queries per record type (``plans``, ``jobs``, ``keys``).
"""
