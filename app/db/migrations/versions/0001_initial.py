"""Plans, jobs, idempotency keys and API-key hashes.

Revision ID: 0001
Revises:
Create Date: 2026-12-14
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

UTC_TIME = sa.DateTime(timezone=True)

SQLITE_IMMUTABLE = """
CREATE TRIGGER plans_immutable BEFORE UPDATE ON plans
BEGIN SELECT RAISE(ABORT, 'plans are immutable'); END
"""
POSTGRES_IMMUTABLE = (
    """
    CREATE FUNCTION loopbend_plans_immutable() RETURNS trigger LANGUAGE plpgsql AS $$
    BEGIN RAISE EXCEPTION 'plans are immutable'; END $$
    """,
    """
    CREATE TRIGGER plans_immutable BEFORE UPDATE ON plans
    FOR EACH ROW EXECUTE FUNCTION loopbend_plans_immutable()
    """,
)


def upgrade() -> None:
    op.create_table(
        "plans",
        sa.Column("id", sa.String(27), primary_key=True),
        sa.Column("client", sa.String(64), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("reference", sa.String(128), nullable=True),
        sa.Column("request_json", sa.Text(), nullable=False),
        sa.Column("response_json", sa.Text(), nullable=False),
        sa.Column("package_version", sa.String(64), nullable=False),
        sa.Column("model_version", sa.String(96), nullable=False),
        sa.Column("model_fingerprint", sa.String(64), nullable=False),
        sa.Column("case_sha256", sa.String(64), nullable=False),
        sa.Column("requested_at", UTC_TIME, nullable=False),
        sa.Column("created_at", UTC_TIME, nullable=False),
    )
    op.create_index("ix_plans_client_created", "plans", ["client", "created_at", "id"])
    op.create_index(
        "ix_plans_client_reference_created", "plans", ["client", "reference", "created_at", "id"]
    )
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(27), primary_key=True),
        sa.Column("client", sa.String(64), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("request_json", sa.Text(), nullable=False),
        sa.Column("case_sha256", sa.String(64), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("result_json", sa.Text(), nullable=True),
        sa.Column("error_json", sa.Text(), nullable=True),
        sa.Column("package_version", sa.String(64), nullable=True),
        sa.Column("model_version", sa.String(96), nullable=True),
        sa.Column("model_fingerprint", sa.String(64), nullable=True),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("runner", sa.String(128), nullable=True),
        sa.Column("lease_until", UTC_TIME, nullable=True),
        sa.Column("created_at", UTC_TIME, nullable=False),
        sa.Column("started_at", UTC_TIME, nullable=True),
        sa.Column("finished_at", UTC_TIME, nullable=True),
        sa.Column("updated_at", UTC_TIME, nullable=False),
    )
    op.create_index("ix_jobs_status_created", "jobs", ["status", "created_at"])
    op.create_index("ix_jobs_client_created", "jobs", ["client", "created_at", "id"])
    op.create_table(
        "idempotency_keys",
        sa.Column("client", sa.String(64), primary_key=True),
        sa.Column("scope", sa.String(16), primary_key=True),
        sa.Column("key", sa.String(200), primary_key=True),
        sa.Column("request_sha256", sa.String(64), nullable=False),
        sa.Column("target_id", sa.String(27), nullable=False),
        sa.Column("created_at", UTC_TIME, nullable=False),
    )
    op.create_table(
        "api_keys",
        sa.Column("client", sa.String(64), primary_key=True),
        sa.Column("key_sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("created_at", UTC_TIME, nullable=False),
    )
    # A plan is a record of what was answered: the database itself refuses to change one.
    if op.get_bind().dialect.name == "postgresql":
        for statement in POSTGRES_IMMUTABLE:
            op.execute(statement)
    else:
        op.execute(SQLITE_IMMUTABLE)


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP TRIGGER IF EXISTS plans_immutable ON plans")
        op.execute("DROP FUNCTION IF EXISTS loopbend_plans_immutable()")
    for table in ("api_keys", "idempotency_keys", "jobs", "plans"):
        op.drop_table(table)
