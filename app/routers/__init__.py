"""Every router of the service, in the order they appear in the docs."""

from __future__ import annotations

from app.routers import (
    anatomy,
    beam,
    bendmap,
    calibrate,
    cases,
    health,
    jobs,
    ops,
    optimise,
    page,
    plans,
    plot,
    simulate,
    sweep,
)

ALL_ROUTERS = [
    health.router,
    ops.router,
    cases.router,
    beam.router,
    simulate.router,
    optimise.router,
    calibrate.router,  # POST /v1/calibrate
    plot.router,  # POST /v1/simulate/plot
    bendmap.router,  # POST /v1/map, /v1/map/plot
    sweep.router,  # POST /v1/sweep
    page.router,  # GET /, the planning page
    plans.router,  # /v1/plans: stored, immutable records
    jobs.router,  # /v1/jobs: background work
    anatomy.router,  # /v1/anatomy: a patient's own molar from its mesh
]
