"""What the service opens at start beside the solver pool, and closes at the end.

The database (migrated to the newest revision and checked: ``app.db.admin``), the job
runner (which first queues again the jobs a crashed process left running), and the API
keys stored in the database (re-read every ``KEY_REFRESH_S`` seconds, so ``loopbend keys
add`` needs no restart).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import anyio

from app.db import admin
from app.db import keys as db_keys
from app.services.runner import JobRunner
from app.settings import Settings
from app.storage import Storage

log = logging.getLogger("loopbend.storage")
KEY_REFRESH_S = 5.0


@asynccontextmanager
async def storage_lifespan(app: Any, settings: Settings, pool: Any) -> AsyncIterator[None]:
    """Open the database, start the job runner and the key refresh; undo them at the end."""
    storage = await anyio.to_thread.run_sync(admin.open_for_service, settings)
    keyring = getattr(app.state, "keyring", None)
    if keyring is not None:
        keyring.set_stored(await storage.call(db_keys.all_hashes))
    runner = JobRunner(
        storage,
        pool,
        concurrency=settings.effective_job_concurrency(),
        timeout_s=settings.job_timeout_s,
    )
    await runner.start()
    app.state.storage = storage
    app.state.runner = runner
    refresh = asyncio.create_task(_refresh_keys(storage, keyring))
    try:
        yield
    finally:
        refresh.cancel()
        with contextlib.suppress(BaseException):
            await refresh
        await runner.close()
        app.state.runner = None
        app.state.storage = None
        storage.close()


async def _refresh_keys(storage: Storage, keyring: Any) -> None:
    while keyring is not None:
        await asyncio.sleep(KEY_REFRESH_S)
        try:
            keyring.set_stored(await storage.call(db_keys.all_hashes))
        except Exception:  # noqa: BLE001 - keep the keys we have; retry at the next turn
            log.exception("could not re-read the API keys")
