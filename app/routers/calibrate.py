"""POST /v1/calibrate: fit named model parameters to observations, with uncertainty."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import post_kind

router = APIRouter(prefix="/v1", tags=["calibration"])

post_kind(
    router,
    "calibrate",
    "/calibrate",
    observe_solver=True,
    summary="Fit model parameters to your own FE runs or measured tooth movement",
    description=(
        "Weighted least squares (IPOPT, exact Jacobians through the rollout, every parameter "
        "on a log scale) of the parameters named in `fit` from the catalogue "
        "friction_coefficient, pdl_youngs_modulus_MPa, cr_apical_mm, cr_lingual_mm, "
        "bend_element_length_tip_mm, bend_element_length_toe_mm, protraction_force_N; "
        "bounds default to the case schema's limits, the start to the case's value. An "
        "observation gives bends (angles or moment pairs), optionally its run length "
        "`steps`, and any of tip_deg, rotation_deg, mesial_mm, net_force_N: a number (final "
        "value), {value, sigma, step} or a list of those (sigma defaults: 0.5 deg, 0.1 mm, "
        "0.05 N). The answer: fitted values, Gauss-Newton standard errors scaled by "
        "SSR / (n - p) when n > p, 95 % intervals, the correlation matrix, residuals, an "
        "identifiability block (combinations the data cannot fix, |corr| > 0.95, relative "
        "errors > 50 %), the solver report as in /v1/optimise and the calibrated case, "
        "which /v1/simulate and /v1/optimise accept unchanged. At most 50 observations "
        "(422 limit_exceeded). An observation whose run closes the space at the start "
        "values is 422 `run_within_space` naming `observations.<i>.steps`. A fit stopped by "
        "the time limit is 422 `fit_time_limit` (no values; submit it as a job: POST "
        "/v1/jobs with kind calibrate). A fit stopped at the iteration limit answers 200 "
        "with `solver.success` false, the best point found and the caveat "
        "`fit_not_converged`; observations without bends are the caveat "
        "`observation_bends_empty`."
    ),
)
