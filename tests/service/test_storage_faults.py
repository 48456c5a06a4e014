"""Storage faults on a served SQLite database: each answers 503 ``storage_unavailable``
naming its cause (never 500), ``/readyz`` names the failed check, requests that need no
database keep working, and the service recovers by itself once the fault is gone.

The faults are real ones: a small tmpfs filled up (disk full), a read-only bind mount of
the data directory (read-only), random bytes over the file's pages (corrupt), the file
deleted or replaced. Mounting needs root (CAP_SYS_ADMIN); without it those tests are
skipped with that reason.
"""

from __future__ import annotations

import gc
import os
import shutil
import sqlite3
import subprocess
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.settings import Settings
from tests.service import fakes

DB = "loopbend.sqlite3"
JOBS = {"simulate": fakes.pid, "beam": fakes.beam_job}
"""Jobs that need no CasADi: a simulate job is only something to store."""
JOB = {"kind": "simulate", "request": {}}


def _can_mount() -> str | None:
    """None if this process can mount a tmpfs, else why not."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return "mounting a filesystem needs root and mount(8)"
    probe = Path(f"/tmp/loopbend-mount-probe-{os.getpid()}")
    probe.mkdir(exist_ok=True)
    try:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(probe)], capture_output=True
        )
        if done.returncode != 0:
            return f"mount refused here: {done.stderr.decode().strip()}"
        subprocess.run(["umount", str(probe)], check=True)
        return None
    finally:
        probe.rmdir()


MOUNT_SKIP = _can_mount()
needs_mount = pytest.mark.skipif(MOUNT_SKIP is not None, reason=str(MOUNT_SKIP))


def mount(*args: str) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(["mount", *args], capture_output=True)


def umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


def serving(data_dir: Path) -> TestClient:
    """The app on ``data_dir`` with one solver worker and no CasADi (fake jobs)."""
    from app.main import create_app

    settings = Settings(data_dir=data_dir, solver_processes=1, request_timeout_s=60.0)
    return TestClient(create_app(settings, jobs=JOBS, warm_up=None))


def wait_ready(client: TestClient, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while (r := client.get("/readyz")).status_code != 200:
        assert time.monotonic() < deadline, r.json()
        time.sleep(0.1)


def expire_probe(client: TestClient) -> None:
    """Forget the cached readiness answer (as PROBE_CACHE_S passing would)."""
    client.app.state.storage._probe = None


def assert_storage_503(response, cause: str) -> None:
    assert response.status_code == 503, response.text
    body = response.json()
    assert body["error"] == "storage_unavailable", body
    assert [d["rule"] for d in body["details"]] == [cause], body
    assert int(response.headers["Retry-After"]) >= 1


def assert_not_ready(client: TestClient, check: str, cause: str) -> None:
    expire_probe(client)
    r = client.get("/readyz")
    assert r.status_code == 503, r.text
    detail = r.json()["details"][0]
    assert (detail["field"], detail["rule"]) == (f"readyz.{check}", cause), r.json()


def assert_no_storage_needed_works(client: TestClient) -> None:
    assert client.get("/healthz").status_code == 200
    r = client.post("/v1/beam", json={})
    assert r.status_code == 200, r.text


@pytest.fixture
def small_disk(tmp_path):
    """A 6 MB tmpfs, unmounted afterwards."""
    if MOUNT_SKIP:
        pytest.skip(MOUNT_SKIP)
    disk = tmp_path / "disk"
    disk.mkdir()
    done = mount("-t", "tmpfs", "-o", "size=6m", "tmpfs", str(disk))
    assert done.returncode == 0, done.stderr
    yield disk
    umount(disk)


@pytest.fixture
def bind(tmp_path):
    """(directory, its bind mount): the mount can be made read-only and writable again."""
    if MOUNT_SKIP:
        pytest.skip(MOUNT_SKIP)
    base, view = tmp_path / "base", tmp_path / "view"
    base.mkdir()
    view.mkdir()
    done = mount("--bind", str(base), str(view))
    assert done.returncode == 0, done.stderr
    yield base, view
    umount(view)


def fill(disk: Path) -> None:
    """Write zeros until the filesystem has no space left."""
    with open(disk / "filler", "wb") as out:
        block = b"\0" * 65536
        try:
            while True:
                out.write(block)
                out.flush()
        except OSError:
            pass


@needs_mount
def test_disk_full_is_a_503_and_freeing_space_recovers(small_disk):
    with serving(small_disk / "data") as client:
        wait_ready(client)
        acknowledged = [client.post("/v1/jobs", json=JOB).json()["id"] for _ in range(3)]
        fill(small_disk)
        statuses = []
        for _ in range(40):
            r = client.post("/v1/jobs", json=JOB)
            statuses.append(r.status_code)
            if r.status_code == 202:
                acknowledged.append(r.json()["id"])
            else:
                assert_storage_503(r, "disk_full")
                break
        assert statuses[-1] == 503, statuses
        assert_not_ready(client, "database_write", "disk_full")
        assert_no_storage_needed_works(client)

        (small_disk / "filler").unlink()  # space freed: no restart
        r = client.post("/v1/jobs", json=JOB)
        assert r.status_code == 202, r.text
        acknowledged.append(r.json()["id"])
        expire_probe(client)
        assert client.get("/readyz").status_code == 200
        for job_id in acknowledged:  # every acknowledged write is there
            assert client.get(f"/v1/jobs/{job_id}").status_code == 200


def remount(view: Path, mode: str, client: TestClient) -> None:
    """Remount the bind mount ``mode`` (ro or rw). Linux refuses a read-only remount while
    a file on it is open for writing, so the app's idle connections are closed first
    (retried: the job runner opens one now and then)."""
    for _ in range(200):
        client.app.state.storage.engine.dispose()
        gc.collect()  # connections checked in to a disposed pool close when collected
        if mount("-o", f"remount,{mode},bind", str(view)).returncode == 0:
            return
        time.sleep(0.02)
    raise AssertionError(f"could not remount {view} {mode}")


@needs_mount
def test_read_only_is_a_503_and_writable_again_recovers(bind):
    _, view = bind
    with serving(view) as client:
        wait_ready(client)
        first = client.post("/v1/jobs", json=JOB)
        assert first.status_code == 202, first.text
        remount(view, "ro", client)
        try:
            for _ in range(3):  # stays a 503, never a 500
                assert_storage_503(client.post("/v1/jobs", json=JOB), "read_only")
            assert_not_ready(client, "database_write", "read_only")
            assert_no_storage_needed_works(client)
        finally:
            remount(view, "rw", client)
        r = client.post("/v1/jobs", json=JOB)  # writable again: no restart
        assert r.status_code == 202, r.text
        assert client.get(f"/v1/jobs/{first.json()['id']}").status_code == 200
        expire_probe(client)
        assert client.get("/readyz").status_code == 200


def corrupt(path: Path) -> None:
    """Random bytes over every page but the first (the schema stays readable)."""
    pages = path.stat().st_size // 4096
    subprocess.run(
        [
            "dd",
            "if=/dev/urandom",
            f"of={path}",
            "bs=4096",
            "seek=1",
            f"count={pages - 1}",
            "conv=notrunc",
        ],
        check=True,
        capture_output=True,
    )


def test_damaged_pages_are_a_503_naming_corruption(tmp_path):
    with serving(tmp_path) as client:
        wait_ready(client)
        for _ in range(30):
            assert client.post("/v1/jobs", json=JOB).status_code == 202
        storage = client.app.state.storage
        with sqlite3.connect(tmp_path / DB) as db:  # all pages in the main file
            db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        storage.engine.dispose()
        corrupt(tmp_path / DB)
        assert_storage_503(client.get("/v1/jobs"), "corrupt")
        assert_not_ready(client, "database_write", "corrupt")
        assert_no_storage_needed_works(client)


def test_a_deleted_database_file_is_a_503_and_no_write_is_acknowledged(tmp_path):
    with serving(tmp_path) as client:
        wait_ready(client)
        kept = client.post("/v1/jobs", json=JOB).json()["id"]
        (tmp_path / DB).unlink()
        for _ in range(5):
            assert_storage_503(client.post("/v1/jobs", json=JOB), "file_replaced")
        assert_storage_503(client.get(f"/v1/jobs/{kept}"), "file_replaced")
        assert_not_ready(client, "database_file", "file_replaced")
        assert_no_storage_needed_works(client)


def test_a_replaced_database_file_is_a_503(tmp_path):
    with serving(tmp_path) as client:
        wait_ready(client)
        assert client.post("/v1/jobs", json=JOB).status_code == 202
        shutil.copy(tmp_path / DB, tmp_path / "other.sqlite3")
        os.replace(tmp_path / "other.sqlite3", tmp_path / DB)
        assert_storage_503(client.post("/v1/jobs", json=JOB), "file_replaced")
        assert_storage_503(client.get("/v1/jobs"), "file_replaced")
