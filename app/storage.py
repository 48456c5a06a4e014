"""The service's database handle: engine, sessions, migrations at start, calls off the loop.

``Storage.open(settings)`` builds the engine for the configured database and brings it to
the newest migration; ``await storage.call(fn, *args)`` runs ``fn(session, *args)`` in a
worker thread with a fresh session (database calls never block the event loop).

A storage failure (``app.db.faults``) raises ``StorageUnavailable`` with its cause class
(answered 503 ``storage_unavailable``) and disposes the engine's connections, so that the
next call opens fresh ones: once the fault is gone the service works again, no restart.
An SQLite file is remembered by device and inode when opened: a call finding it deleted
or replaced fails (before and after its work), so no write into a vanished file is ever
acknowledged.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import anyio
from sqlalchemy import Engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from app.db import faults, migrate
from app.db.engine import database_url, describe, make_engine, session_factory
from app.db.faults import StorageUnavailable
from app.settings import Settings

log = logging.getLogger("loopbend.storage")
T = TypeVar("T")
PROBE_CACHE_S = 3.0
"""A readiness probe's answer is reused for this long (s)."""
PROBE_TIMEOUT_S = 2.0
"""A probe that has not answered in this long (s) counts as failed (``unreachable``)."""


@dataclass(frozen=True)
class ProbeResult:
    """The outcome of the readiness probe: ``check`` names the failed check (``None`` if
    all passed), ``cause`` its class (``app.db.faults``)."""

    check: str | None = None
    cause: str | None = None
    message: str = "ok"

    @property
    def ok(self) -> bool:
        return self.check is None


def write_and_read(session: Session) -> str | None:
    """A real write (the migration record rewritten as it is) and a read of it back; the
    revision read. Cheap: one row, one page."""
    with session.begin():
        session.execute(text("UPDATE alembic_version SET version_num = version_num"))
        return session.execute(text("SELECT version_num FROM alembic_version")).scalar()


class Storage:
    """One engine and its session factory."""

    def __init__(self, engine: Engine, url: str) -> None:
        self.engine = engine
        self.url = url
        self.sessions: sessionmaker[Session] = session_factory(engine)
        parsed = make_url(url)
        sqlite = parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "")
        self.sqlite_path: Path | None = (
            Path(parsed.database) if sqlite and parsed.database != ":memory:" else None
        )
        self.identity: tuple[int, int] | None = None
        self._probe_lock = threading.Lock()
        self._probe: tuple[float, ProbeResult] | None = None
        self._probing = False
        self.failing: str | None = None
        """The cause of the last failure while it lasts (logged once, not per call)."""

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
        """Run the migrations up to the newest; returns the revision. Remembers the SQLite
        file's identity (device, inode) from here on."""
        revision = migrate.upgrade(self.engine)
        self.remember_identity()
        log.info("database %s at revision %s", self.description, revision)
        return revision

    def remember_identity(self) -> None:
        """Take the SQLite file now at the path as the one this service serves."""
        if self.sqlite_path is not None:
            st = os.stat(self.sqlite_path)
            self.identity = (st.st_dev, st.st_ino)

    def check_identity(self) -> None:
        """StorageUnavailable (``file_replaced``) if the SQLite file opened at start was
        deleted or another file took its place."""
        if self.identity is None or self.sqlite_path is None:
            return
        try:
            st = os.stat(self.sqlite_path)
        except FileNotFoundError:
            what = "was deleted"
        else:
            if (st.st_dev, st.st_ino) == self.identity:
                return
            what = "was replaced by another file"
        self.engine.dispose()
        failure = StorageUnavailable(
            faults.FILE_REPLACED,
            f"the database file {self.sqlite_path} {what} while the service ran "
            f"(opened as device {self.identity[0]}, inode {self.identity[1]})",
        )
        self._failed(failure)
        raise failure

    def _failed(self, failure: StorageUnavailable) -> None:
        if self.failing != failure.cause:
            log.error("database %s unavailable: %s", self.description, failure.message)
        self.failing = failure.cause

    def unavailable(self, exc: BaseException) -> StorageUnavailable | None:
        """``exc`` as a StorageUnavailable (connections disposed), or None if it is not a
        storage failure."""
        cause = faults.classify(exc, self.sqlite_path)
        if cause is None:
            return None
        self.engine.dispose()  # the next call opens new connections
        original = getattr(exc, "orig", None) or exc
        reason = str(original).strip().splitlines()[0] if str(original).strip() else cause
        failure = StorageUnavailable(cause, f"({cause}) {reason}")
        self._failed(failure)
        return failure

    def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(session, *args)`` with a fresh session, here and now; StorageUnavailable
        for a storage failure (the file's identity is checked before and after)."""
        self.check_identity()
        try:
            with self.sessions() as session:
                result = fn(session, *args)
        except StorageUnavailable:
            raise
        except Exception as exc:
            failure = self.unavailable(exc)
            if failure is None:
                raise
            raise failure from exc
        self.check_identity()
        if self.failing is not None:
            log.warning("database %s available again", self.description)
            self.failing = None
        return result

    async def call(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(session, *args)`` in a worker thread."""
        return await anyio.to_thread.run_sync(self.run, fn, *args)

    # ---- readiness

    def probe_now(self) -> ProbeResult:
        """The checks, here and now: the file is the one opened (``database_file``), and a
        write and a read back succeed (``database_write``)."""
        try:
            self.check_identity()
        except StorageUnavailable as exc:
            return ProbeResult("database_file", exc.cause, exc.message)
        try:
            self.run(write_and_read)
        except StorageUnavailable as exc:
            check = "database_file" if exc.cause == faults.FILE_REPLACED else "database_write"
            return ProbeResult(check, exc.cause, exc.message)
        return ProbeResult()

    async def probe(self) -> ProbeResult:
        """The readiness probe, reused for ``PROBE_CACHE_S``; a probe that takes longer
        than ``PROBE_TIMEOUT_S`` fails as ``unreachable`` (and is not started again
        while it still runs)."""
        now = time.monotonic()
        cached = self._probe
        if cached is not None and now - cached[0] < PROBE_CACHE_S:
            return cached[1]
        with self._probe_lock:
            if self._probing:
                return ProbeResult(
                    "database_write",
                    faults.UNREACHABLE,
                    "the previous write-and-read probe has not answered yet",
                )
            self._probing = True

        def probe() -> ProbeResult:
            try:
                result = self.probe_now()
            finally:
                with self._probe_lock:
                    self._probing = False
            self._probe = (time.monotonic(), result)
            return result

        try:
            with anyio.fail_after(PROBE_TIMEOUT_S):
                return await anyio.to_thread.run_sync(probe, abandon_on_cancel=True)
        except TimeoutError:
            result = ProbeResult(
                "database_write",
                faults.UNREACHABLE,
                f"the write-and-read probe did not answer within {PROBE_TIMEOUT_S:g} s",
            )
            self._probe = (time.monotonic(), result)
            return result

    def close(self) -> None:
        self.engine.dispose()
