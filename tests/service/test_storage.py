"""The database: migrations build exactly the models' tables, run twice harmlessly, and
SQLite runs in WAL mode under the data directory; ``loopbend db upgrade`` does the same."""

from __future__ import annotations

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext

from app.db import migrate
from app.db.models import Base
from app.settings import Settings
from app.storage import Storage
from tests.service.dbtest import BACKENDS, fresh_database, run_cli


@pytest.fixture(params=BACKENDS)
def settings(request, tmp_path):
    with fresh_database(request.param, tmp_path / "data") as db:
        yield Settings(**db)


def test_migrations_build_the_models_tables_and_are_idempotent(settings):
    storage = Storage.from_settings(settings)
    assert migrate.current_revision(storage.engine) is None
    assert storage.upgrade() == migrate.head_revision()
    assert storage.upgrade() == migrate.head_revision()  # a second start changes nothing
    with storage.engine.connect() as connection:
        drift = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert drift == [], drift
    with storage.engine.begin() as connection:
        migrate.command.downgrade(migrate.alembic_config(connection), "base")
    assert migrate.current_revision(storage.engine) is None
    storage.close()


def test_sqlite_lives_in_the_data_directory_in_wal_mode(tmp_path):
    storage = Storage.from_settings(Settings(data_dir=tmp_path / "fresh" / "dir"))
    storage.upgrade()
    assert (tmp_path / "fresh" / "dir" / "loopbend.sqlite3").is_file()
    with storage.engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
    storage.close()


@pytest.mark.slow  # runs the command line in subprocesses
def test_db_upgrade_on_the_command_line(settings):
    before = run_cli(settings, "db", "current")
    assert before.returncode == 0 and "revision None" in before.stdout, before
    up = run_cli(settings, "db", "upgrade")
    assert up.returncode == 0, up.stderr
    assert f"revision {migrate.head_revision()}" in up.stdout
    if settings.database_url is not None:  # the password never reaches the terminal
        password = settings.database_url.get_secret_value().partition("@")[0].rpartition(":")
        if password[1] and password[2] and "//" not in password[2]:
            assert password[2] not in up.stdout


def test_a_bad_database_url_is_refused_clearly():
    with pytest.raises(ValueError, match="postgresql\\+psycopg"):
        Storage.from_settings(Settings(database_url="mysql://x/y"))
