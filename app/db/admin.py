"""The database as an operator handles it: the check at start, ``loopbend db check`` and
``loopbend db backup PATH``.

At start (``open_for_service``) the database is migrated, an SQLite file gets a quick
integrity check, and a write is read back; any failure ends the start with one line
(``StartRefused``) naming the database, this process's uid and what to do. A backup is
SQLite's online backup (the service may keep running), written beside its target and
renamed into place once complete and checked; PostgreSQL is backed up with ``pg_dump``.
"""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

from sqlalchemy import text

from app.db import faults, migrate
from app.settings import Settings
from app.storage import Storage, write_and_read

PG_DUMP_HINT = (
    "PostgreSQL: back up with pg_dump --format=custom --file PATH DBURL and restore with "
    "pg_restore --clean --dbname DBURL PATH (DBURL: LOOPBEND_DATABASE_URL without "
    "'+psycopg')"
)


class StartRefused(Exception):
    """The service must not start on this database; the message is one line."""


def _whoami() -> str:
    return f"uid {os.getuid()} (gid {os.getgid()})"


def _owner(path: Path) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return f"owner uid {st.st_uid}, mode {st.st_mode & 0o777:o}"


def _read_only_filesystem(directory: Path) -> bool:
    try:
        return bool(os.statvfs(directory).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def _what_to_do(storage: Storage, cause: str) -> str:
    path = storage.sqlite_path
    if path is None:
        if cause == faults.UNREACHABLE:
            return "check LOOPBEND_DATABASE_URL and that the server accepts connections"
        return faults.ADVICE[cause]
    directory = path.parent
    if cause == faults.READ_ONLY:
        if _read_only_filesystem(directory):
            return (
                f"the filesystem of {directory} is mounted read-only: mount it read-write "
                "(in the container image: the data volume must not be mounted read-only)"
            )
        return (
            f"make {directory} ({_owner(directory)}) and the files in it writable by uid "
            f"{os.getuid()}, e.g. chown -R {os.getuid()}:{os.getgid()} {directory} (in the "
            f"container image: the data volume must be owned by uid {os.getuid()})"
        )
    if cause == faults.DISK_FULL:
        return f"free space on the filesystem of {directory}"
    if cause == faults.CORRUPT:
        return (
            f"stop, move {path} aside and restore the last backup (loopbend db check PATH "
            "tells a good one), or start with an empty database"
        )
    return faults.ADVICE[cause]


def refused(storage: Storage, cause: str, reason: str) -> StartRefused:
    """The one line that ends a start."""
    where = storage.sqlite_path or storage.description
    return StartRefused(
        f"cannot use the database {where} as {_whoami()}: {cause}: {reason}. "
        f"What to do: {_what_to_do(storage, cause)}"
    )


def _first_line(exc: BaseException) -> str:
    original = getattr(exc, "orig", None) or exc
    return (str(original).strip().splitlines() or [type(exc).__name__])[0]


def quick_check(storage: Storage) -> str:
    """SQLite's ``PRAGMA quick_check`` (first complaint, or 'ok'); 'ok' on PostgreSQL."""
    if storage.sqlite_path is None:
        return "ok"
    with storage.engine.connect() as connection:
        rows = connection.exec_driver_sql("PRAGMA quick_check").scalars().all()
    return "ok" if rows == ["ok"] else str(rows[0])


def open_for_service(settings: Settings) -> Storage:
    """The database migrated, checked and known writable; StartRefused otherwise."""
    try:
        storage = Storage.from_settings(settings)
    except ValueError as exc:  # not a database URL this service can use
        raise StartRefused(f"{exc}. What to do: correct LOOPBEND_DATABASE_URL") from None
    except OSError as exc:  # the SQLite directory cannot be made
        directory = Path(settings.data_dir).resolve()
        cause = faults.classify(exc) or faults.UNREACHABLE
        raise StartRefused(
            f"cannot use the database directory {directory} as {_whoami()}: {cause}: "
            f"{exc.strerror}. What to do: create it writable by uid {os.getuid()} (in the "
            f"container image: the data volume owned by uid {os.getuid()})"
        ) from None
    try:
        if storage.sqlite_path is not None and storage.sqlite_path.exists():
            verdict = quick_check(storage)  # before a migration writes to a damaged file
            if verdict != "ok":
                raise refused(storage, faults.CORRUPT, f"PRAGMA quick_check: {verdict}")
        storage.upgrade()
        storage.run(write_and_read)
    except StartRefused:
        storage.close()
        raise
    except Exception as exc:
        storage.close()
        cause = getattr(exc, "cause", None) or faults.classify(exc, storage.sqlite_path)
        if cause is None:
            raise
        raise refused(storage, cause, _first_line(exc)) from None
    return storage


# ---- loopbend db check / backup


def check_file(path: Path) -> list[tuple[str, bool, str]]:
    """(check, passed, what was found) for an SQLite file, read only (e.g. a backup)."""
    if not path.is_file():
        return [("file", False, f"{path} is not a file")]
    results: list[tuple[str, bool, str]] = []
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            rows = [r[0] for r in db.execute("PRAGMA integrity_check")]
            results.append(("integrity", rows == ["ok"], "ok" if rows == ["ok"] else rows[0]))
            revision = db.execute("SELECT version_num FROM alembic_version").fetchone()
    except sqlite3.DatabaseError as exc:
        return [*results, ("integrity", False, str(exc))]
    head = migrate.head_revision()
    found = revision[0] if revision else None
    state = "newest" if found == head else f"newest is {head}"
    results.append(("revision", found is not None, f"{found} ({state})"))
    return results


def check(storage: Storage) -> list[tuple[str, bool, str]]:
    """(check, passed, what was found) for the service's database: reachable, revision,
    integrity (SQLite, full ``integrity_check``), a write read back."""
    path = storage.sqlite_path
    if path is not None and not path.is_file():
        return [("file", False, f"{path} does not exist (the service creates it at start)")]
    results: list[tuple[str, bool, str]] = []
    try:
        revision = migrate.current_revision(storage.engine)
    except Exception as exc:  # noqa: BLE001 - reported, not raised
        return [("connect", False, _first_line(exc))]
    head = migrate.head_revision()
    state = "newest" if revision == head else f"newest is {head}: run loopbend db upgrade"
    results.append(("revision", revision == head, f"{revision} ({state})"))
    if storage.sqlite_path is not None:
        try:
            with storage.engine.connect() as connection:
                rows = connection.execute(text("PRAGMA integrity_check")).scalars().all()
            verdict = "ok" if rows == ["ok"] else "; ".join(map(str, rows[:5]))
        except Exception as exc:  # noqa: BLE001
            verdict = _first_line(exc)
        results.append(("integrity", verdict == "ok", verdict))
        st = os.stat(storage.sqlite_path)
        results.append(
            (
                "file",
                True,
                f"{storage.sqlite_path}: device {st.st_dev}, inode {st.st_ino}, "
                f"{_owner(storage.sqlite_path)}; this process {_whoami()}",
            )
        )
    if revision is not None:
        try:
            storage.run(write_and_read)
            results.append(("write", True, "a write was read back"))
        except Exception as exc:  # noqa: BLE001
            cause = getattr(exc, "cause", None) or faults.classify(exc, storage.sqlite_path)
            results.append(("write", False, f"{cause}: {_first_line(exc)}"))
    return results


def backup(storage: Storage, target: Path) -> int:
    """Copy the SQLite database to ``target`` with SQLite's online backup (writers may go
    on meanwhile); returns the pages copied. ValueError for PostgreSQL or an existing
    target; the copy is written to ``target``.partial and renamed once checked."""
    if storage.sqlite_path is None:
        raise ValueError(PG_DUMP_HINT)
    target = Path(target)
    if target.exists():
        raise ValueError(f"{target} exists: choose a new name (a backup never overwrites)")
    partial = target.with_name(target.name + ".partial")
    partial.unlink(missing_ok=True)
    source = sqlite3.connect(f"file:{storage.sqlite_path}?mode=ro", uri=True)
    copy = sqlite3.connect(partial)
    try:
        source.backup(copy, pages=1024)
        pages = copy.execute("PRAGMA page_count").fetchone()[0]
        copy.execute("PRAGMA journal_mode=DELETE")  # one self-contained file
        verdict = copy.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        copy.close()
        source.close()
    if verdict != "ok":
        partial.unlink(missing_ok=True)
        raise ValueError(f"the copy failed its integrity check: {verdict}")
    os.replace(partial, target)
    return pages


def command(action: str, path: str | None, settings: Settings) -> int:
    """``loopbend db check [PATH]`` and ``loopbend db backup PATH``: what they print, and
    the exit status (0 passed, 1 a check failed, 2 a usage error)."""
    import sys

    if action == "backup" and not path:
        print("error: loopbend db backup PATH: the backup's path is missing", file=sys.stderr)
        return 2
    if action == "check" and path:
        results = check_file(Path(path))
        where = path
    else:
        storage = Storage.from_settings(settings)
        try:
            if action == "backup":
                try:
                    pages = backup(storage, Path(path or ""))
                except ValueError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return 2
                print(f"backed up {storage.description} to {path} ({pages} pages, checked)")
                return 0
            results = check(storage)
            where = storage.description
        finally:
            storage.close()
    print(f"database {where}")
    for name, passed, found in results:
        print(f"{'ok  ' if passed else 'FAIL'} {name}: {found}")
    return 0 if all(passed for _, passed, _ in results) else 1
