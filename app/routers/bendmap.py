"""POST /v1/map and POST /v1/map/plot: the final state over a grid of bends."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import FigureRoutes, post_figures, post_kind

router = APIRouter(prefix="/v1", tags=["bend map"])

post_kind(
    router,
    "map",
    "/map",
    summary="The final tip, rotation, movement and force over a grid of bends",
    description=(
        "Every point of the grid (tip-back by toe-in in deg, or the moment pairs m1 by m2 in "
        "N mm; default 0 to 25 deg every 1 deg, 676 points) is a forward run of `case.steps` "
        "steps, exactly as `/v1/simulate` runs it; all of them are computed in one "
        "vectorised evaluation on both cores. Arrays are indexed [i][j], i along tip-back "
        "(m1), j along toe-in (m2). Tip positive = mesial crown tip, rotation positive = "
        "mesial-in, mesial positive = towards the premolar. `assumptions`, "
        "`steps_completed` and `closed_space` say what each point assumed; a point whose "
        "step rule diverges is null and listed in `rejected`. Points per map and points "
        "times steps are limited (422 `limit_exceeded` says the largest allowed)."
    ),
)

_PLOT_DESCRIPTION = (
    "The map of `/v1/map` (same body) as a figure: the larger of |final tip| and "
    "|final rotation| in grey, the final tip = 0 and final rotation = 0 contours, the "
    "region within 1 deg of upright shaded, and marked: the optimum (`/v1/optimise`, "
    "objective 'final', unless `mark_optimum` is false), the beam-theory suggestion "
    "and the paper's FE runs (printed angles on an angle grid, applied moment pairs on "
    "a moment grid). Axes titled with their sign conventions (positive tip-back opposes "
    "mesial crown tip, positive toe-in opposes mesial-in rotation)."
)

post_figures(
    router,
    FigureRoutes(
        kind="map_plot",
        path="/map/plot",
        figure="The map figure",
        summary="Plot the bend map",
        description=_PLOT_DESCRIPTION,
        any_format_answer="The map figure (image/png or image/svg+xml, as `format` asks).",
        any_format_description=_PLOT_DESCRIPTION,
    ),
)
