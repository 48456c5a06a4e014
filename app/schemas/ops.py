"""The probes' answers: liveness (/healthz) and readiness with the pool's counts (/readyz)."""

from __future__ import annotations

from pydantic import BaseModel, Field


class Health(BaseModel):
    """Liveness answer."""

    status: str = Field(description="'ok' when the process is alive.")
    version: str = Field(description="Service version.")


class Readiness(BaseModel):
    """Readiness answer with the solver pool's counts."""

    status: str = Field(description="'ready' when solver workers are built and accepting.")
    processes: int = Field(description="Configured solver worker processes.")
    idle: int = Field(description="Warmed-up workers waiting for a job.")
    busy: int = Field(description="Workers running a job.")
    starting: int = Field(description="Workers being started or warmed up.")
    in_flight: int = Field(description="Solver requests admitted and not yet answered.")
    max_in_flight: int = Field(description="Bound on in-flight solver requests (then 503).")
    restarts: int = Field(description="Workers killed and replaced since start.")
