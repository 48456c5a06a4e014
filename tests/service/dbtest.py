"""Databases for the storage tests: a temporary SQLite file always, PostgreSQL when
``LOOPBEND_TEST_DATABASE_URL`` names a server (``.ci/run`` starts a throwaway one and
sets it); without it the PostgreSQL cases are reported skipped with that reason."""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

PG_ENV = "LOOPBEND_TEST_DATABASE_URL"
PG_SKIP = (
    f"PostgreSQL not available: {PG_ENV} is not set (.ci/run installs PostgreSQL and "
    "starts a throwaway server for these tests)"
)
BACKENDS = ["sqlite", "postgresql"]


def run_cli(settings: object, *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m app.cli ARGS`` on the database of ``settings`` (its data directory or
    database URL), output captured as text, 120 s at most."""
    env = {"PATH": "/usr/bin:/bin", "LOOPBEND_DATA_DIR": str(settings.data_dir)}
    if settings.database_url is not None:
        env["LOOPBEND_DATABASE_URL"] = settings.database_url.get_secret_value()
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@contextmanager
def fresh_database(backend: str, directory: Path) -> Iterator[dict]:
    """Settings overrides for an empty database of ``backend`` (dropped afterwards)."""
    if backend == "sqlite":
        yield {"data_dir": directory, "database_url": None}
        return
    base = os.environ.get(PG_ENV)
    if not base:
        pytest.skip(PG_SKIP)
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    name = f"loopbend_test_{secrets.token_hex(4)}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(base).set(database=name).render_as_string(hide_password=False)
    try:
        yield {"data_dir": directory, "database_url": url}
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()
