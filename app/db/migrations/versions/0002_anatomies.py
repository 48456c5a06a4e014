"""Anatomies: patients' teeth from their meshes (POST /v1/anatomy).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "anatomies",
        sa.Column("id", sa.String(27), primary_key=True),
        sa.Column("client", sa.String(64), nullable=False),
        sa.Column("tooth_fdi", sa.Integer(), nullable=False),
        sa.Column("mesh_sha256", sa.String(64), nullable=False),
        sa.Column("record_json", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_anatomies_client_created", "anatomies", ["client", "created_at", "id"])


def downgrade() -> None:
    op.drop_table("anatomies")
