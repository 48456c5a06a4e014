"""Shared fixtures."""

from __future__ import annotations

import time
import warnings

import pytest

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
