"""Storage faults: which failures of the database mean "storage unavailable", and why.

``classify(exc, sqlite_path)`` names the cause class of a database error, or None for an
error that is a bug (or a rule such as a duplicate key) rather than the storage failing:

- ``disk_full``: no space left (SQLite "database or disk is full", PostgreSQL 53100);
- ``read_only``: the file, its directory or the filesystem cannot be written (SQLite
  "readonly database", EROFS, PostgreSQL 25006);
- ``corrupt``: damaged pages ("database disk image is malformed", "file is not a
  database", PostgreSQL XX001 / XX002);
- ``file_replaced``: the SQLite file was deleted or replaced while serving;
- ``unreachable``: anything else that keeps the database from answering (connection
  refused or lost, lock wait over, a disk I/O error).
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from sqlalchemy import exc as sa_exc

DISK_FULL, READ_ONLY, CORRUPT, FILE_REPLACED, UNREACHABLE = (
    "disk_full",
    "read_only",
    "corrupt",
    "file_replaced",
    "unreachable",
)
CAUSES = (DISK_FULL, READ_ONLY, CORRUPT, FILE_REPLACED, UNREACHABLE)
_SQLSTATES = {
    "53100": DISK_FULL,
    "25006": READ_ONLY,
    "XX001": CORRUPT,
    "XX002": CORRUPT,
}
_BUG_TEXTS = ("no such table", "no such column", "syntax error", "has no column")


class StorageUnavailable(Exception):
    """The database cannot be used now; ``cause`` is one of ``CAUSES``."""

    def __init__(self, cause: str, message: str) -> None:
        super().__init__(message)
        self.cause = cause
        self.message = message


def filesystem_cause(path: Path | None) -> str | None:
    """What the filesystem says about the SQLite file at ``path``: read_only (read-only
    filesystem or directory not writable), disk_full (no free blocks), or None."""
    if path is None:
        return None
    directory = path.parent
    try:
        fs = os.statvfs(directory)
    except OSError:
        return None
    if fs.f_flag & os.ST_RDONLY or not os.access(directory, os.W_OK):
        return READ_ONLY
    if path.exists() and not os.access(path, os.W_OK):
        return READ_ONLY
    if fs.f_bavail == 0:
        return DISK_FULL
    return None


def classify(exc: BaseException, sqlite_path: Path | None = None) -> str | None:
    """The cause class of ``exc`` (one of ``CAUSES``), or None if it is not a storage
    failure (a bug, a duplicate key, a value the database refuses)."""
    if isinstance(exc, OSError):
        if exc.errno == errno.ENOSPC:
            return DISK_FULL
        if exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            return READ_ONLY
        return UNREACHABLE
    if isinstance(exc, sa_exc.IntegrityError | sa_exc.DataError | sa_exc.ProgrammingError):
        return None
    if not isinstance(exc, sa_exc.DBAPIError | sa_exc.DisconnectionError):
        return None
    original = getattr(exc, "orig", None) or exc
    state = getattr(original, "sqlstate", None)
    if state:
        if state in _SQLSTATES:
            return _SQLSTATES[state]
        if state.startswith(("08", "57P", "53")):
            return UNREACHABLE
        return None
    text = str(original).lower()
    if any(bug in text for bug in _BUG_TEXTS):
        return None
    if "disk is full" in text:
        return DISK_FULL
    if "readonly" in text or "read-only" in text:
        return READ_ONLY
    if "malformed" in text or "not a database" in text or "corrupt" in text:
        return CORRUPT
    lost = getattr(exc, "connection_invalidated", False)
    if isinstance(exc, sa_exc.OperationalError | sa_exc.InterfaceError) or lost:
        return filesystem_cause(sqlite_path) or UNREACHABLE
    if isinstance(exc, sa_exc.DatabaseError):
        return filesystem_cause(sqlite_path) or CORRUPT
    return None


ADVICE = {
    DISK_FULL: "free space on the database's filesystem; the service recovers by itself",
    READ_ONLY: "make the database's file and directory writable by the service's user; "
    "the service recovers by itself",
    CORRUPT: "stop the service and restore the last backup (loopbend db check names the damage)",
    FILE_REPLACED: "the file the service opened is gone or another one took its place; "
    "restore it, or restart the service to open the file now at that path",
    UNREACHABLE: "check that the database server (or disk) answers; "
    "the service reconnects by itself",
}

WORDS = {
    DISK_FULL: "the database's disk is full",
    READ_ONLY: "the database cannot be written (read-only)",
    CORRUPT: "the database file is damaged",
    FILE_REPLACED: "the database file was deleted or replaced",
    UNREACHABLE: "the database does not answer",
}
