"""Shared fixtures: the session's client, and the whole API on a real database (``api``:
one app per backend, shared by the storage tests)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass

import pytest

from app.security import key_sha256
from tests.service.dbtest import BACKENDS, fresh_database

# The tests never touch the repository's ./data nor a database the environment names: the
# app they import keeps its database in a temporary directory, removed at the end.
_DATA_DIR = tempfile.mkdtemp(prefix="loopbend-test-data-")
os.environ["LOOPBEND_DATA_DIR"] = _DATA_DIR
os.environ.pop("LOOPBEND_DATABASE_URL", None)
atexit.register(shutil.rmtree, _DATA_DIR, ignore_errors=True)

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient


@pytest.fixture(scope="session")
def client():
    """The service app with its lifespan up, once its solver workers have warmed up (on a
    loaded machine that can take longer than one request's time limit)."""
    from app.main import app

    with TestClient(app) as c:
        deadline = time.monotonic() + app.state.settings.worker_startup_timeout_s
        while c.get("/readyz").status_code != 200:
            assert time.monotonic() < deadline, "solver workers did not start"
            time.sleep(0.1)
        yield c


def wait_ready(client, timeout_s: float = 120.0) -> None:
    """Wait until /readyz answers 200: the workers warm up again after a test restarted
    one, which a loaded machine slows down."""
    deadline = time.monotonic() + timeout_s
    while client.get("/readyz").status_code != 200 and time.monotonic() < deadline:
        time.sleep(0.1)


@pytest.fixture(scope="module")
def ready_client(client):
    """The session's client, its workers ready at the start of the module."""
    wait_ready(client)
    return client


# ---- the whole API on a real database

KEY_A = "alice-key-0123456789abcdef"
KEY_B = "bob-key-fedcba9876543210"
AS_A = {"Authorization": f"Bearer {KEY_A}"}
AS_B = {"Authorization": f"Bearer {KEY_B}"}
OWNER_A = "alice"
"""The client name that AS_A authenticates as."""


@dataclass
class Api:
    client: TestClient
    backend: str
    storage: object

    def post(self, path: str, body: dict, who: dict = AS_A, **headers: str):
        return self.client.post(path, json=body, headers={**who, **headers})

    def get(self, path: str, who: dict = AS_A, **params: object):
        return self.client.get(path, headers=who, params=params)

    def wait_job(self, job_id: str, who: dict = AS_A, timeout_s: float = 120.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while True:
            body = self.get(f"/v1/jobs/{job_id}", who).json()
            if body["status"] in ("succeeded", "failed", "cancelled"):
                return body
            assert time.monotonic() < deadline, body
            time.sleep(0.05)


@pytest.fixture(scope="session", params=BACKENDS)
def api(request, tmp_path_factory):
    from app.main import create_app
    from app.settings import Settings

    with fresh_database(request.param, tmp_path_factory.mktemp(f"db-{request.param}")) as db:
        settings = Settings(
            solver_processes=2,
            request_timeout_s=60.0,
            ipopt_max_wall_s=60.0,  # a loaded test machine must not cut a solve short
            max_inflight=64,
            api_keys={"alice": key_sha256(KEY_A), "bob": key_sha256(KEY_B)},
            **db,
        )
        app = create_app(settings)
        with TestClient(app) as client:
            deadline = time.monotonic() + 180
            while client.get("/readyz").status_code != 200:
                assert time.monotonic() < deadline, client.get("/readyz").json()
                time.sleep(0.05)
            yield Api(client, request.param, app.state.storage)
