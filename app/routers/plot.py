"""POST /v1/simulate/plot: the forward run as a figure (PNG or SVG), rendered in a worker."""

from __future__ import annotations

import base64
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Request
from fastapi.responses import Response
from pydantic import Field

from app import limits
from app.errors import SOLVER_RESPONSES
from app.schemas import SimulateRequest
from solver.plot import CONTENT_TYPES, case_title, render_simulation_plot

router = APIRouter(prefix="/v1", tags=["forward model"])


class PlotRequest(SimulateRequest):
    """The body of /v1/simulate plus the image format and the unbent overlay."""

    format: Literal["png", "svg"] = Field(
        "png", description="Image format: 'png' (1000 x 750 px) or 'svg' (text kept as text).",
        examples=["png"],
    )
    compare_without_bends: bool = Field(
        False, description="Overlay the same case run without bends (dashed).", examples=[True],
    )


PLOT_EXAMPLES = {
    "paper_bodily_compare": {
        "summary": "The paper's bodily bends (11.5 / 9.9 deg) against no bends, PNG",
        "value": {"bends": {"tip_back_deg": 11.5, "toe_in_deg": 9.9}, "history_every": 10,
                  "compare_without_bends": True},
    },
    "no_bends_svg": {
        "summary": "The paper's case without bends, SVG",
        "value": {"history_every": 10, "format": "svg"},
    },
}


def render_plot(payload: dict) -> tuple[bytes, str]:
    """Validate ``payload`` (a PlotRequest as JSON), run the simulation(s), draw the figure.

    Returns the image bytes and their content type. Runs inside a solver worker (and in
    the CLI); the history and bends are those /v1/simulate answers for the same body.
    """
    from app.jobs import run_job

    request = PlotRequest.model_validate(payload)
    simulate_body = request.model_dump(mode="json", exclude={"format", "compare_without_bends"})
    run = run_job("simulate", simulate_body)
    unbent = None
    if request.compare_without_bends:
        without = {key: value for key, value in simulate_body.items() if key != "bends"}
        unbent = run_job("simulate", without)["history"]
    data = render_simulation_plot(
        run["history"],
        fmt=request.format,
        tip_back_deg=run["bends"]["tip_back_deg"],
        toe_in_deg=run["bends"]["toe_in_deg"],
        compare_history=unbent,
        title=case_title(request.case),
    )
    return data, CONTENT_TYPES[request.format]


def plot_job(payload: dict) -> dict:
    """Worker job: the figure as ``{"content_type", "data_b64"}`` (JSON-able, picklable)."""
    data, content_type = render_plot(payload)
    return {"content_type": content_type, "data_b64": base64.b64encode(data).decode("ascii")}


JOBS = {"plot": plot_job}
"""For ``SolverPool(extra_jobs="app.routers.plot")``; the service registers it in app.jobs."""


@router.post(
    "/simulate/plot",
    response_class=Response,
    responses={
        200: {
            "description": "The figure: tip, rotation, mesial and vertical movement against "
            "step (image/png or image/svg+xml, as `format` asks).",
            "content": {"image/png": {"schema": {"type": "string", "format": "binary"}},
                        "image/svg+xml": {"schema": {"type": "string"}}},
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
async def post_simulate_plot(
    request: Request,
    body: Annotated[PlotRequest, Body(openapi_examples=PLOT_EXAMPLES)],
) -> Response:
    limits.check_steps(body.case)
    limits.check_history(body.case.steps, body.history_every)
    result = await request.app.state.pool.run("plot", body.model_dump(mode="json"))
    return Response(
        content=base64.b64decode(result["data_b64"]),
        media_type=result["content_type"],
        headers={"cache-control": "no-store"},
    )
