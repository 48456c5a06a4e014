"""POST /v1/simulate/plot: the forward run as a figure (PNG or SVG), rendered in a worker."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from app.deps import PlotBody, PoolDep
from app.errors import SOLVER_RESPONSES
from app.services import figures

router = APIRouter(prefix="/v1", tags=["forward model"])


_DESCRIPTION = (
    "Runs the same forward simulation as `/v1/simulate` (same body) and answers a figure "
    "instead of JSON: four panels against remodelling step, each titled with its sign "
    "convention: tip (deg, positive = mesial crown tip), rotation (deg, positive = "
    "mesial-in), mesial movement of the bracket (mm, positive towards the premolar) and "
    "vertical movement (mm, positive = occlusal, extrusion). `compare_without_bends: true` "
    "overlays the unbent run, dashed, with a legend. Rendered server-side with matplotlib in "
    "the solver worker pool."
)


def _image_route(fmt: str, size: str) -> None:
    async def post_simulate_plot_image(request: Request, body: PlotBody, pool: PoolDep) -> Response:
        result = await pool.run("plot", figures.with_format(body, fmt))
        return figures.response(result, request.headers.get("accept"))

    post_simulate_plot_image.__name__ = f"post_simulate_plot_{fmt}"
    router.post(
        f"/simulate/plot/{fmt}",
        response_class=Response,
        responses={
            200: {
                "description": f"The figure as {figures.FORMATS[fmt]} ({size}); the same bytes "
                "as application/octet-stream when Accept asks for that alone.",
                "content": figures.content(fmt),
            },
            **SOLVER_RESPONSES,
        },
        summary=f"Plot the simulated protraction ({fmt.upper()})",
        description=_DESCRIPTION + f" Answers {figures.FORMATS[fmt]} only; `format` in the "
        f"body may be left out (a different one is 422).",
    )(post_simulate_plot_image)


_image_route("png", "1000 x 750 px")
_image_route("svg", "text kept as text")


@router.post(
    "/simulate/plot",
    include_in_schema=False,
    response_class=Response,
    responses={
        200: {
            "description": "The figure: tip, rotation, mesial and vertical movement against "
            "step (image/png or image/svg+xml, as `format` asks).",
            "content": figures.CONTENT,
        },
        **SOLVER_RESPONSES,
    },
    summary="Plot the simulated protraction (PNG or SVG)",
    description=(
        "Runs the same forward simulation as `/v1/simulate` (same body) and answers a figure "
        "instead of JSON: four panels against remodelling step, each titled with its sign "
        "convention: tip (deg, positive = mesial crown tip), rotation (deg, positive = "
        "mesial-in), mesial movement of the bracket (mm, positive towards the premolar) and "
        "vertical movement (mm, positive = occlusal, extrusion). `format` 'png' (1000 x 750 "
        "px) or 'svg'; `compare_without_bends: true` overlays the unbent run, dashed, with a "
        "legend. Rendered server-side with matplotlib in the solver worker pool."
    ),
)
async def post_simulate_plot(body: PlotBody, pool: PoolDep) -> Response:
    return figures.response(await pool.run("plot", body.model_dump(mode="json")))
