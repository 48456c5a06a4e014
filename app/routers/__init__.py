"""Every router of the service, in the order they appear in the docs."""

from __future__ import annotations

from app.routers import beam, cases, health

ALL_ROUTERS = [health.router, cases.router, beam.router]
