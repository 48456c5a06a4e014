"""The database as an operator meets it: a start on a damaged or unwritable database ends
with one line naming the path, the uid and what to do (no traceback); ``loopbend db
backup PATH`` copies a live SQLite database, ``loopbend db check`` tells a good file from
a damaged one, and the documented restore (OPERATIONS.md) brings back the backup's rows.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys

import pytest

from app.db import keys as db_keys
from app.settings import Settings
from app.storage import Storage
from tests.service.dbtest import BACKENDS, fresh_database, run_cli
from tests.service.test_crash import free_port
from tests.service.test_storage_faults import DB, MOUNT_SKIP, corrupt, mount, umount

pytestmark = pytest.mark.slow  # the command line, in subprocesses


def database_with_keys(data_dir, names) -> Settings:
    """An SQLite database in ``data_dir`` holding a key hash per name."""
    settings = Settings(data_dir=data_dir)
    storage = Storage.from_settings(settings)
    storage.upgrade()
    for name in names:
        storage.run(db_keys.add, name, hashlib.sha256(name.encode()).hexdigest())
    storage.close()
    return settings


def stored_clients(settings: Settings) -> list[str]:
    storage = Storage.from_settings(settings)
    try:
        return sorted(storage.run(db_keys.all_hashes))
    finally:
        storage.close()


def serve(data_dir, **extra: str) -> subprocess.CompletedProcess[str]:
    """``loopbend serve`` on ``data_dir`` (a free port, one solver worker); 60 s at most
    (a start that goes on to serve fails the test by its timeout)."""
    env = {
        "PATH": "/usr/bin:/bin",
        "LOOPBEND_DATA_DIR": str(data_dir),
        "LOOPBEND_SOLVER_PROCESSES": "1",
        **extra,
    }
    command = [sys.executable, "-m", "app.cli", "serve", "--port", str(free_port())]
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=60)


def assert_one_line_refusal(done: subprocess.CompletedProcess, *needles: str) -> None:
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    for needle in (f"uid {os.getuid()}", "What to do", *needles):
        assert needle in lines[0], (needle, lines[0])


def test_a_damaged_database_ends_the_start_with_one_line(tmp_path):
    database_with_keys(tmp_path, [f"client{i}" for i in range(300)])
    corrupt(tmp_path / DB)
    done = serve(tmp_path)
    assert_one_line_refusal(done, str(tmp_path / DB), "corrupt", "backup")


def test_an_unreachable_postgresql_ends_the_start_with_one_line(tmp_path):
    url = f"postgresql+psycopg://loopbend:hunter22@127.0.0.1:{free_port()}/loopbend"
    done = serve(tmp_path, LOOPBEND_DATABASE_URL=url)
    assert_one_line_refusal(done, "unreachable", "LOOPBEND_DATABASE_URL", "127.0.0.1")
    assert "hunter22" not in done.stderr


@pytest.mark.skipif(MOUNT_SKIP is not None, reason=str(MOUNT_SKIP))
@pytest.mark.parametrize("existing", [True, False], ids=["existing", "empty"])
def test_an_unwritable_data_directory_ends_the_start_with_one_line(tmp_path, existing):
    base, view = tmp_path / "base", tmp_path / "view"
    base.mkdir()
    view.mkdir()
    if existing:
        database_with_keys(base, ["alice"])
    assert mount("--bind", str(base), str(view)).returncode == 0
    try:
        assert mount("-o", "remount,ro,bind", str(view)).returncode == 0
        done = serve(view)
    finally:
        umount(view)
    assert_one_line_refusal(done, str(view), "read_only", "read-only", "volume")


def test_backup_check_and_restore(tmp_path):
    data = tmp_path / "data"
    settings = database_with_keys(data, ["alice", "bob"])
    target = tmp_path / "backups" / "loopbend-1.sqlite3"
    target.parent.mkdir()
    done = run_cli(settings, "db", "backup", str(target))
    assert done.returncode == 0, done.stderr
    assert target.is_file() and not target.with_name(target.name + ".partial").exists()
    again = run_cli(settings, "db", "backup", str(target))
    assert again.returncode == 2 and "exists" in again.stderr  # never overwritten

    checked = run_cli(settings, "db", "check", str(target))
    assert checked.returncode == 0, checked.stdout
    assert "ok   integrity: ok" in checked.stdout
    live = run_cli(settings, "db", "check")
    assert live.returncode == 0 and "ok   write" in live.stdout, live.stdout

    database_with_keys(data, ["carol"])  # written after the backup
    assert stored_clients(settings) == ["alice", "bob", "carol"]
    # the restore of OPERATIONS.md: (service stopped) the backup in place of the file,
    # its -wal and -shm removed, then loopbend db check
    for suffix in ("-wal", "-shm"):
        (data / f"{DB}{suffix}").unlink(missing_ok=True)
    shutil.copyfile(target, data / DB)
    restored = run_cli(settings, "db", "check")
    assert restored.returncode == 0, restored.stdout
    assert stored_clients(settings) == ["alice", "bob"]

    corrupt(target)
    damaged = run_cli(settings, "db", "check", str(target))
    assert damaged.returncode == 1 and "FAIL integrity" in damaged.stdout, damaged.stdout


@pytest.fixture(params=BACKENDS)
def any_backend(request, tmp_path):
    with fresh_database(request.param, tmp_path / "data") as db:
        yield request.param, Settings(**db)


def test_db_check_on_either_backend_and_pg_dump_for_postgresql(any_backend, tmp_path):
    backend, settings = any_backend
    assert run_cli(settings, "db", "upgrade").returncode == 0
    checked = run_cli(settings, "db", "check")
    assert checked.returncode == 0, checked.stdout
    assert "ok   revision" in checked.stdout and "ok   write" in checked.stdout
    backup = run_cli(settings, "db", "backup", str(tmp_path / "copy"))
    if backend == "postgresql":
        assert backup.returncode == 2 and "pg_dump" in backup.stderr, backup
    else:
        assert backup.returncode == 0, backup.stderr
