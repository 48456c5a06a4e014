"""POST /v1/simulate/plot: the forward run as a figure (PNG or SVG), rendered in a worker."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import FigureRoutes, post_figures

router = APIRouter(prefix="/v1", tags=["forward model"])

post_figures(
    router,
    FigureRoutes(
        kind="plot",
        path="/simulate/plot",
        figure="The figure",
        sizes={"png": "1000 x 750 px", "svg": "text kept as text"},
        summary="Plot the simulated protraction",
        description=(
            "Runs the same forward simulation as `/v1/simulate` (same body) and answers a "
            "figure instead of JSON: four panels against remodelling step, each titled with its "
            "sign convention: tip (deg, positive = mesial crown tip), rotation (deg, positive = "
            "mesial-in), mesial movement of the bracket (mm, positive towards the premolar) and "
            "vertical movement (mm, positive = occlusal, extrusion). `compare_without_bends: "
            "true` overlays the unbent run, dashed, with a legend. Rendered server-side with "
            "matplotlib in the solver worker pool."
        ),
        any_format_answer="The figure: tip, rotation, mesial and vertical movement against "
        "step (image/png or image/svg+xml, as `format` asks).",
        any_format_description=(
            "Runs the same forward simulation as `/v1/simulate` (same body) and answers a "
            "figure instead of JSON: four panels against remodelling step, each titled with its "
            "sign convention: tip (deg, positive = mesial crown tip), rotation (deg, positive = "
            "mesial-in), mesial movement of the bracket (mm, positive towards the premolar) and "
            "vertical movement (mm, positive = occlusal, extrusion). `format` 'png' (1000 x 750 "
            "px) or 'svg'; `compare_without_bends: true` overlays the unbent run, dashed, with a "
            "legend. Rendered server-side with matplotlib in the solver worker pool."
        ),
    ),
)
