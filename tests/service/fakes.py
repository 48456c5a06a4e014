"""Fake jobs for solver-pool tests: slow, stuck, failing and dying ones, and a job table.

Pools built with ``FAKE_JOBS`` and no warm-up never build CasADi. Every function is at
module level so that it pickles by reference into a spawned worker.
"""

from __future__ import annotations

import os
import time

from app.errors import ServiceError
from app.services.beam import beam_job


def sleep(payload: dict) -> dict:
    time.sleep(float(payload.get("s", 30.0)))
    return {"slept": payload.get("s")}


def spin(payload: dict) -> dict:
    """Burn CPU without ever yielding (like a stuck numerical loop)."""
    end = time.monotonic() + float(payload.get("s", 30.0))
    x = 0
    while time.monotonic() < end:
        x += 1
    return {"x": x}


def pid(payload: dict) -> dict:
    return {
        "pid": os.getpid(),
        "omp": os.environ.get("OMP_NUM_THREADS"),
        "casadi_loaded": "casadi" in __import__("sys").modules,
    }


def reject(payload: dict) -> dict:
    raise ValueError("the loop cannot reach the premolar: space already closed")


def boom(payload: dict) -> dict:
    raise RuntimeError("secret internal detail")


def die(payload: dict) -> dict:
    os._exit(3)


def big(payload: dict) -> dict:
    return {"rows": [{"step": i, "tip_deg": 0.1 * i} for i in range(int(payload["n"]))]}


def service(payload: dict) -> dict:
    raise ServiceError(
        409, "conflict", "a job's own error", [{"field": "x", "rule": "r", "message": "m"}]
    )


def steps(payload: dict) -> dict:
    """Report progress ``n`` times, ``s`` seconds apart (a map or sweep in miniature)."""
    from app import progress

    n, pause = int(payload.get("n", 5)), float(payload.get("s", 0.15))
    for i in range(1, n + 1):
        time.sleep(pause)
        progress.report(i / n)
    return {"steps": n, "tag": payload.get("tag")}


FAKE_JOBS = {
    "sleep": sleep,
    "spin": spin,
    "pid": pid,
    "reject": reject,
    "boom": boom,
    "die": die,
    "big": big,
    "service": service,
    "beam": beam_job,
    "steps": steps,
}
"""The fakes plus the closed-form beam job (NumPy only, no CasADi)."""
