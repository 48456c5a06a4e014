"""POST /v1/sweep: a bounded parameter sweep answered as a table."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import post_kind

router = APIRouter(prefix="/v1", tags=["sweeps"])

post_kind(
    router,
    "sweep",
    "/sweep",
    summary="Run a parameter sweep: final states over lists or ranges of case fields and bends",
    description=(
        "The body is the JSON of `loopbend sweep`: a base `case`, base `bends` (angles "
        "tip_back_deg / toe_in_deg or moment pairs m1_Nmm / m2_Nmm), and `vary`: dotted case "
        "paths (e.g. mechanics.friction_coefficient, loop.diameter_mm, steps) or bends.* "
        "mapped to a list of values or a range {start, stop, num or step}; `sampling` "
        "'cartesian' (every combination) or 'random' (`samples` rows, `seed`). Each row is a "
        "forward run from the unloaded start, its final state that of the last completed "
        "step; rows are computed in vectorised batches. A case the model rejects gets a row "
        "with its `error`, not a failed request. At most LOOPBEND_MAX_SWEEP_ROWS rows and "
        "LOOPBEND_MAX_BATCH_STEPS steps in all per request (422 `limit_exceeded` with the "
        "largest allowed); larger sweeps run with `loopbend sweep`, locally or on Dask."
    ),
)
