"""What the service opens at start beside the solver pool, and closes at the end: the
database, migrated to the newest revision."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import anyio

from app.settings import Settings
from app.storage import Storage


@asynccontextmanager
async def storage_lifespan(app: Any, settings: Settings, pool: Any) -> AsyncIterator[None]:
    """Open the database (migrated to the newest revision); close it at the end."""
    storage = Storage.from_settings(settings)
    await anyio.to_thread.run_sync(storage.upgrade)
    app.state.storage = storage
    try:
        yield
    finally:
        app.state.storage = None
        storage.close()
