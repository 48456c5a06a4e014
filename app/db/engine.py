"""The database engine: an SQLite file (WAL) under the data directory, or PostgreSQL.

``LOOPBEND_DATABASE_URL`` (``postgresql+psycopg://user:password@host:port/dbname``) picks
PostgreSQL; otherwise the database is ``$LOOPBEND_DATA_DIR/loopbend.sqlite3`` (default
``./data``), created on first start. SQLite runs in WAL mode with ``synchronous=NORMAL``
(a committed transaction survives a crash of the process; a power cut may lose the last
few) and waits up to 30 s for a lock instead of failing at once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

SQLITE_FILE = "loopbend.sqlite3"
LOCK_WAIT_S = 30


def database_url(database_url: str | None, data_dir: str | Path) -> str:
    """The URL to use: ``database_url`` when given, else the SQLite file in ``data_dir``."""
    if database_url:
        return database_url
    return f"sqlite:///{Path(data_dir).resolve() / SQLITE_FILE}"


def describe(url: str) -> str:
    """The URL with any password hidden (for logs and the command line)."""
    return make_url(url).render_as_string(hide_password=True)


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute(f"PRAGMA busy_timeout={LOCK_WAIT_S * 1000}")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.close()


def make_engine(url: str) -> Engine:
    """An engine for ``url`` (sqlite or postgresql+psycopg); creates the SQLite directory."""
    parsed = make_url(url)
    backend = parsed.get_backend_name()
    if backend == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(
            url, connect_args={"check_same_thread": False, "timeout": LOCK_WAIT_S}
        )
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    if backend == "postgresql":
        return create_engine(url, pool_pre_ping=True, pool_size=5, max_overflow=10)
    raise ValueError(
        f"unsupported database {describe(url)!r}: use sqlite:///PATH or "
        "postgresql+psycopg://USER:PASSWORD@HOST:PORT/DBNAME"
    )


def session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after commit."""
    return sessionmaker(engine, expire_on_commit=False)
