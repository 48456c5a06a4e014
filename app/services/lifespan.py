"""What the service opens at start beside the solver pool, and closes at the end.

The database (migrated to the newest revision) and the job runner (which first queues
again the jobs a crashed process left running).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import anyio

from app.services.runner import JobRunner
from app.settings import Settings
from app.storage import Storage


@asynccontextmanager
async def storage_lifespan(app: Any, settings: Settings, pool: Any) -> AsyncIterator[None]:
    """Open the database and start the job runner; undo them at the end."""
    storage = Storage.from_settings(settings)
    await anyio.to_thread.run_sync(storage.upgrade)
    runner = JobRunner(
        storage,
        pool,
        concurrency=settings.effective_job_concurrency(),
        timeout_s=settings.job_timeout_s,
    )
    await runner.start()
    app.state.storage = storage
    app.state.runner = runner
    try:
        yield
    finally:
        await runner.close()
        app.state.runner = None
        app.state.storage = None
        storage.close()
