"""The forward run as a figure (PNG or SVG), and the unbent run beside it if asked."""

from __future__ import annotations

from app.schemas.simulate import PlotRequest
from app.services import figures
from app.services.simulate import simulate_job


def render_plot(payload: dict) -> tuple[bytes, str]:
    """Validate ``payload`` (a PlotRequest as JSON), run the simulation(s), draw the figure.

    Returns the image bytes and their content type. The history and bends are those
    /v1/simulate answers for the same body.
    """
    from solver.api import PLOT_CONTENT_TYPES, case_title, render_simulation_plot

    request = PlotRequest.model_validate(payload)
    simulate_body = request.model_dump(mode="json", exclude={"format", "compare_without_bends"})
    run = simulate_job(simulate_body)
    unbent = unbent_closed_at = None
    if request.compare_without_bends:
        without = {key: value for key, value in simulate_body.items() if key != "bends"}
        unbent_run = simulate_job(without)
        unbent, unbent_closed_at = unbent_run["history"], unbent_run["closed_at_step"]
    data = render_simulation_plot(
        run["history"],
        fmt=request.format,
        tip_back_deg=run["bends"]["tip_back_deg"],
        toe_in_deg=run["bends"]["toe_in_deg"],
        compare_history=unbent,
        title=case_title(request.case),
        closed_at_step=run["closed_at_step"],
        compare_closed_at_step=unbent_closed_at,
        steps_requested=request.case.steps,
    )
    return data, PLOT_CONTENT_TYPES[request.format]


def plot_job(payload: dict) -> dict:
    """Worker job: the figure as ``{"content_type", "data_b64"}`` (JSON-able, picklable)."""
    data, content_type = render_plot(payload)
    return figures.encoded(data, content_type)
