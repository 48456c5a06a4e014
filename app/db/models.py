"""The tables (SQLAlchemy 2 declarative models). Change them only with a new migration.

Timestamps are UTC (``UTCDateTime``); answers are stored as canonical JSON text
(``app.services.provenance.canonical_json``) and requests as compact JSON in their own
key order (``compact_json``), so that what was asked and answered is kept byte for byte.
No table holds an API key: ``api_keys`` holds SHA-256 digests only, and records name
their owner by client name.
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import DateTime, Float, Index, Integer, String, Text, TypeDecorator
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

ID_LENGTH = 27  # "pl_" or "jb_" and 24 hex digits
CLIENT_LENGTH = 64
REFERENCE_LENGTH = 128
IDEMPOTENCY_KEY_LENGTH = 200


class UTCDateTime(TypeDecorator):
    """An aware UTC datetime in Python; naive UTC in SQLite, timestamptz in PostgreSQL."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("timestamps must be timezone-aware (UTC)")
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    pass


class Plan(Base):
    """An immutable record of one computation: what was asked, what was answered, by what.

    ``request_json`` is the full request with every default filled in, ``response_json``
    the full answer (canonical JSON). ``reference`` is the clinic's opaque identifier.
    """

    __tablename__ = "plans"

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    client: Mapped[str] = mapped_column(String(CLIENT_LENGTH))
    kind: Mapped[str] = mapped_column(String(32))
    reference: Mapped[str | None] = mapped_column(String(REFERENCE_LENGTH))
    request_json: Mapped[str] = mapped_column(Text)
    response_json: Mapped[str] = mapped_column(Text)
    package_version: Mapped[str] = mapped_column(String(64))
    model_version: Mapped[str] = mapped_column(String(96))
    model_fingerprint: Mapped[str] = mapped_column(String(64))
    case_sha256: Mapped[str] = mapped_column(String(64))
    requested_at: Mapped[datetime] = mapped_column(UTCDateTime)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    __table_args__ = (
        Index("ix_plans_client_created", "client", "created_at", "id"),
        Index("ix_plans_client_reference_created", "client", "reference", "created_at", "id"),
    )


class Job(Base):
    """Work run in the background on the solver pool; survives a restart.

    ``status``: queued, running, succeeded, failed, cancelled. ``runner`` and
    ``lease_until`` name the server process running it and how long its claim holds.
    """

    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    client: Mapped[str] = mapped_column(String(CLIENT_LENGTH))
    kind: Mapped[str] = mapped_column(String(32))
    request_json: Mapped[str] = mapped_column(Text)
    case_sha256: Mapped[str] = mapped_column(String(64))
    status: Mapped[str] = mapped_column(String(16))
    progress: Mapped[float] = mapped_column(Float)
    result_json: Mapped[str | None] = mapped_column(Text)
    error_json: Mapped[str | None] = mapped_column(Text)
    package_version: Mapped[str | None] = mapped_column(String(64))
    model_version: Mapped[str | None] = mapped_column(String(96))
    model_fingerprint: Mapped[str | None] = mapped_column(String(64))
    attempts: Mapped[int] = mapped_column(Integer)
    runner: Mapped[str | None] = mapped_column(String(128))
    lease_until: Mapped[datetime | None] = mapped_column(UTCDateTime)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime)

    __table_args__ = (
        Index("ix_jobs_status_created", "status", "created_at"),
        Index("ix_jobs_client_created", "client", "created_at", "id"),
    )


class IdempotencyKey(Base):
    """The first record made for a client's ``Idempotency-Key`` on one route (``scope``)."""

    __tablename__ = "idempotency_keys"

    client: Mapped[str] = mapped_column(String(CLIENT_LENGTH), primary_key=True)
    scope: Mapped[str] = mapped_column(String(16), primary_key=True)
    key: Mapped[str] = mapped_column(String(IDEMPOTENCY_KEY_LENGTH), primary_key=True)
    request_sha256: Mapped[str] = mapped_column(String(64))
    target_id: Mapped[str] = mapped_column(String(ID_LENGTH))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)


class ApiKey(Base):
    """A client's API key, as the SHA-256 of the key only (``loopbend keys add``)."""

    __tablename__ = "api_keys"

    client: Mapped[str] = mapped_column(String(CLIENT_LENGTH), primary_key=True)
    key_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)


class Anatomy(Base):
    """A patient's tooth as the film law sees it (POST /v1/anatomy): the record, not the mesh.

    ``record_json`` is the answer (canonical JSON); ``mesh_sha256`` names the geometry.
    """

    __tablename__ = "anatomies"

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    client: Mapped[str] = mapped_column(String(CLIENT_LENGTH))
    tooth_fdi: Mapped[int] = mapped_column(Integer)
    mesh_sha256: Mapped[str] = mapped_column(String(64))
    record_json: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    __table_args__ = (Index("ix_anatomies_client_created", "client", "created_at", "id"),)
