"""POST /v1/map and POST /v1/map/plot: the final state over a grid of bends."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from app.deps import MapBody, MapPlotBody, PoolDep
from app.errors import SOLVER_RESPONSES
from app.schemas.map import MapResponse
from app.services import figures

router = APIRouter(prefix="/v1", tags=["bend map"])


@router.post(
    "/map",
    response_model=MapResponse,
    responses=SOLVER_RESPONSES,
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
async def post_map(body: MapBody, pool: PoolDep) -> dict:
    return await pool.run("map", body.model_dump(mode="json"))


_PLOT_DESCRIPTION = (
    "The map of `/v1/map` (same body) as a figure: the larger of |final tip| and "
    "|final rotation| in grey, the final tip = 0 and final rotation = 0 contours, the "
    "region within 1 deg of upright shaded, and marked: the optimum (`/v1/optimise`, "
    "objective 'final', unless `mark_optimum` is false), the beam-theory suggestion "
    "and the paper's FE runs (printed angles on an angle grid, applied moment pairs on "
    "a moment grid). Axes titled with their sign conventions (positive tip-back opposes "
    "mesial crown tip, positive toe-in opposes mesial-in rotation)."
)


def _image_route(fmt: str) -> None:
    async def post_map_plot_image(request: Request, body: MapPlotBody, pool: PoolDep) -> Response:
        result = await pool.run("map_plot", figures.with_format(body, fmt))
        return figures.response(result, request.headers.get("accept"))

    post_map_plot_image.__name__ = f"post_map_plot_{fmt}"
    router.post(
        f"/map/plot/{fmt}",
        response_class=Response,
        responses={
            200: {
                "description": f"The map figure as {figures.FORMATS[fmt]}; the same bytes as "
                "application/octet-stream when Accept asks for that alone.",
                "content": figures.content(fmt),
            },
            **SOLVER_RESPONSES,
        },
        summary=f"Plot the bend map ({fmt.upper()})",
        description=_PLOT_DESCRIPTION + f" Answers {figures.FORMATS[fmt]} only; `format` in "
        "the body may be left out (a different one is 422).",
    )(post_map_plot_image)


_image_route("png")
_image_route("svg")


@router.post(
    "/map/plot",
    include_in_schema=False,
    response_class=Response,
    responses={
        200: {
            "description": "The map figure (image/png or image/svg+xml, as `format` asks).",
            "content": figures.CONTENT,
        },
        **SOLVER_RESPONSES,
    },
    summary="Plot the bend map (PNG or SVG)",
    description=(
        "The map of `/v1/map` (same body) as a figure: the larger of |final tip| and "
        "|final rotation| in grey, the final tip = 0 and final rotation = 0 contours, the "
        "region within 1 deg of upright shaded, and marked: the optimum (`/v1/optimise`, "
        "objective 'final', unless `mark_optimum` is false), the beam-theory suggestion "
        "and the paper's FE runs (printed angles on an angle grid, applied moment pairs on "
        "a moment grid). Axes titled with their sign conventions (positive tip-back opposes "
        "mesial crown tip, positive toe-in opposes mesial-in rotation)."
    ),
)
async def post_map_plot(body: MapPlotBody, pool: PoolDep) -> Response:
    return figures.response(await pool.run("map_plot", body.model_dump(mode="json")))
