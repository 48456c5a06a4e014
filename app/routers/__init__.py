"""Every router of the service, in the order they appear in the docs."""

from __future__ import annotations

from app.routers import beam, cases, health, ops, optimise, page, plot, simulate

ALL_ROUTERS = [
    health.router,
    ops.router,
    cases.router,
    beam.router,
    simulate.router,
    optimise.router,
    plot.router,  # POST /v1/simulate/plot
    page.router,  # GET /, the planning page
]
