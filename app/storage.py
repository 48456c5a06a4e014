"""The service's database handle: engine, sessions, migrations at start, calls off the loop.

``Storage.open(settings)`` builds the engine for the configured database and brings it to
the newest migration; ``await storage.call(fn, *args)`` runs ``fn(session, *args)`` in a
worker thread with a fresh session (database calls never block the event loop).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, TypeVar

import anyio
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app.db import migrate
from app.db.engine import database_url, describe, make_engine, session_factory
from app.settings import Settings

log = logging.getLogger("loopbend.storage")
T = TypeVar("T")


class Storage:
    """One engine and its session factory."""

    def __init__(self, engine: Engine, url: str) -> None:
        self.engine = engine
        self.url = url
        self.sessions: sessionmaker[Session] = session_factory(engine)

    @classmethod
    def from_settings(cls, settings: Settings) -> Storage:
        secret = settings.database_url.get_secret_value() if settings.database_url else None
        url = database_url(secret, settings.data_dir)
        return cls(make_engine(url), url)

    @property
    def description(self) -> str:
        """The database URL without its password."""
        return describe(self.url)

    def upgrade(self) -> str | None:
        """Run the migrations up to the newest; returns the revision."""
        revision = migrate.upgrade(self.engine)
        log.info("database %s at revision %s", self.description, revision)
        return revision

    def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(session, *args)`` with a fresh session, here and now."""
        with self.sessions() as session:
            return fn(session, *args)

    async def call(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(session, *args)`` in a worker thread."""
        return await anyio.to_thread.run_sync(self.run, fn, *args)

    def close(self) -> None:
        self.engine.dispose()
