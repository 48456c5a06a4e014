"""Service settings, read from LOOPBEND_* environment variables (README: Configuration)."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

CLIENT_NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")
"""What a client (an API key's owner) may be called."""


class Settings(BaseSettings):
    """Every knob of the running service; each is LOOPBEND_<NAME> in the environment."""

    model_config = SettingsConfigDict(env_prefix="LOOPBEND_", extra="ignore")

    host: str = Field("127.0.0.1", description="Address the server binds to.")
    port: int = Field(8000, ge=1, le=65535, description="TCP port.")
    workers: int = Field(1, ge=1, le=64, description="HTTP worker processes (uvicorn).")
    solver_processes: int = Field(
        2, ge=1, le=64, description="Solver worker processes per HTTP worker."
    )
    solver_start_method: Literal["spawn", "forkserver"] = Field(
        "spawn", description="How solver workers are started (never 'fork')."
    )
    worker_startup_timeout_s: float = Field(
        120.0, gt=0, le=3600, description="Longest a solver worker may take to warm up, s."
    )
    request_timeout_s: float = Field(
        10.0, gt=0, le=600, description="Wall-clock limit of one request's solver work, s."
    )
    max_steps: int = Field(
        20_000, ge=1, le=1_000_000, description="Largest accepted case.steps (the only bound)."
    )
    max_history_rows: int = Field(10_000, ge=2, description="Most history rows in one response.")
    max_body_bytes: int = Field(65_536, ge=1024, description="Largest accepted request body.")
    max_mesh_bytes: int = Field(
        6_000_000, ge=1024, description="Largest body of POST /v1/anatomy (a tooth mesh)."
    )
    max_mesh_faces: int = Field(
        100_000, ge=4, description="Most triangles of a tooth mesh (POST /v1/anatomy)."
    )
    max_scenarios: int = Field(20, ge=1, description="Most robust scenarios in one optimise.")
    max_sweep_rows: int = Field(2_000, ge=1, description="Most rows in one /v1/sweep request.")
    max_map_points: int = Field(2_601, ge=1, description="Most grid points in one bend map.")
    max_batch_steps: int = Field(
        4_000_000, ge=1, description="Most remodelling steps (points times steps) per map or sweep."
    )
    max_inflight: int = Field(
        32, ge=1, description="Solver requests in flight per HTTP worker before 503."
    )
    retry_after_s: int = Field(1, ge=1, le=3600, description="Retry-After sent with a 503, s.")
    ipopt_max_wall_s: float = Field(5.0, gt=0, description="IPOPT wall-time limit per solve, s.")
    idempotency_ttl_h: float = Field(
        24.0, gt=0, description="Hours an Idempotency-Key answers its first record; then new."
    )

    job_ipopt_max_wall_s: float = Field(
        300.0, gt=0, description="IPOPT wall-time limit per solve inside a background job, s."
    )
    api_key: SecretStr | None = Field(
        None, description="When set, every /v1 route requires 'Authorization: Bearer <key>'."
    )
    cors_origins: list[str] = Field(
        default_factory=list, description="CORS allow-list (JSON list); empty = CORS off."
    )
    log_level: str = Field("info", description="Log level.")

    # ---- storage, background jobs and per-client keys
    data_dir: Path = Field(
        Path("data"), description="Directory of the SQLite database, created on first start."
    )
    database_url: SecretStr | None = Field(
        None, description="postgresql+psycopg://USER:PASSWORD@HOST:PORT/DB to use PostgreSQL."
    )
    api_keys: dict[str, str] = Field(
        default_factory=dict, description="Client name -> SHA-256 (hex) of its API key (JSON)."
    )
    job_concurrency: int | None = Field(
        None,
        ge=1,
        le=64,
        description="Background jobs run at once per HTTP worker (default: solver "
        "processes - 1, at least 1).",
    )
    job_timeout_s: float = Field(
        3600.0, gt=0, le=86_400, description="Wall-clock limit of one background job, s."
    )

    @field_validator("database_url", "api_key", mode="before")
    @classmethod
    def _blank_is_none(cls, value: object) -> object:
        """An empty or all-blank LOOPBEND_DATABASE_URL or LOOPBEND_API_KEY is not set."""
        if isinstance(value, str) and not value.strip():
            return None
        return value

    @field_validator("api_keys")
    @classmethod
    def _check_key_hashes(cls, value: dict[str, str]) -> dict[str, str]:
        for name, digest in value.items():
            if not CLIENT_NAME.fullmatch(name):
                raise ValueError(f"client name {name!r} must be 1 to 64 of A-Z a-z 0-9 . _ -")
            if not re.fullmatch(r"[0-9a-fA-F]{64}", digest):
                raise ValueError(f"the key hash of {name!r} must be a SHA-256 in hex (64 digits)")
        return {name: digest.lower() for name, digest in value.items()}

    @property
    def idempotency_ttl_s(self) -> float:
        """``idempotency_ttl_h`` in seconds."""
        return 3600.0 * self.idempotency_ttl_h

    @model_validator(mode="after")
    def _single_key_is_client_default(self) -> Settings:
        if self.api_key is not None and "default" in self.api_keys:
            raise ValueError(
                "LOOPBEND_API_KEYS must not name a client 'default' while "
                "LOOPBEND_API_KEY (client 'default') is set"
            )
        return self

    def effective_job_concurrency(self) -> int:
        """Background jobs at once: the setting, else one fewer than the solver workers."""
        return self.job_concurrency or max(1, self.solver_processes - 1)

    @field_validator("cors_origins")
    @classmethod
    def _strip_origins(cls, value: list[str]) -> list[str]:
        return [origin.strip().rstrip("/") for origin in value if origin.strip()]


_INSTALLED: list[Settings] = []


def get_settings() -> Settings:
    """The process-wide settings: those installed by :func:`install` (a solver worker gets
    its application's), else the LOOPBEND_* environment, read once."""
    return _INSTALLED[-1] if _INSTALLED else _from_environment()


@lru_cache(maxsize=1)
def _from_environment() -> Settings:
    return Settings()


def reread_environment() -> None:
    """Forget the environment read by :func:`get_settings` (it is read again on next use)."""
    _from_environment.cache_clear()


def install(settings: Settings) -> None:
    """Make ``settings`` this process's settings (a solver worker, before its warm-up)."""
    _INSTALLED[:] = [settings]
