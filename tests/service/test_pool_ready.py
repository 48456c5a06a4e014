"""Ready means every solver worker is up, not just the first."""

from __future__ import annotations

import asyncio
import time

from app.pool import SolverPool
from tests.service.fakes import FAKE_JOBS


def test_ready_only_when_every_worker_is_up():
    async def scenario():
        pool = SolverPool(2, timeout_s=30.0, jobs=FAKE_JOBS)
        await pool.start()
        samples = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            stats = pool.stats()
            samples.append((stats["idle"] + stats["busy"], stats["ready"]))
            if stats["ready"]:
                break
            await asyncio.sleep(0.002)
        await pool.close()
        return samples

    samples = asyncio.run(scenario())
    assert samples[-1] == (2, True)
    assert all(not ready for up, ready in samples if up < 2)
