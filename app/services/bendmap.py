"""The bend map and its figure (one vectorised evaluation of every grid point)."""

from __future__ import annotations

import math
from collections.abc import Callable

from app.schemas.map import MapPlotRequest, MapRequest
from app.services import caveats, figures

Progress = Callable[[int, int], None]


def _nullable(grid: object) -> list[list[float | None]]:
    return [[float(v) if math.isfinite(v) else None for v in row] for row in grid.tolist()]


def map_result(req: MapRequest, progress: Progress | None = None):  # noqa: ANN201
    """The solver's BendMap for a validated request (``progress(points_done, points)``)."""
    from solver.api import bend_map, note_request

    note_request(req.case.steps)
    first, second, axes = req.axis_ranges()
    return bend_map(req.case, first, second, axes, progress=progress)


def map_response(result: object) -> dict:
    """A BendMap as the MapResponse JSON."""
    m = result
    rejected = [
        {"i": i, "j": j, "message": e}
        for i, row in enumerate(m.error)
        for j, e in enumerate(row)
        if e is not None
    ]
    return {
        "axes": m.axes,
        "tip_back_deg": m.tip_back_deg.tolist(),
        "toe_in_deg": m.toe_in_deg.tolist(),
        "m1_Nmm": m.m1_Nmm.tolist(),
        "m2_Nmm": m.m2_Nmm.tolist(),
        "tip_deg": _nullable(m.tip_deg),
        "rotation_deg": _nullable(m.rotation_deg),
        "mesial_mm": _nullable(m.mesial_mm),
        "net_force_N": _nullable(m.net_force_N),
        "steps_completed": m.steps_completed.tolist(),
        "closed_space": m.closed_space.tolist(),
        "upright_points": int(m.upright.sum()),
        "points": m.points,
        "steps_requested": m.steps_requested,
        "rejected": rejected,
        "assumptions": m.assumptions(),
        "caveats": caveats.map_notes(m.assumptions()),
        "compiled": m.compiled,
        "threads": m.threads,
        "timing_ms": m.evaluation_ms,
    }


def map_job(payload: dict, progress: Progress | None = None) -> dict:
    """Worker job: a MapRequest as JSON in, the MapResponse as JSON out. Without a
    ``progress`` callback the points done go to ``app.progress`` (a job's progress)."""
    if progress is None:
        progress = _report_fraction
    return map_response(map_result(MapRequest.model_validate(payload), progress))


def _report_fraction(done: int, total: int) -> None:
    from app import progress

    progress.report(done / total if total else 1.0)


def render_map(payload: dict) -> tuple[bytes, str]:
    """Validate ``payload`` (a MapPlotRequest as JSON), compute the map, draw the figure."""
    from solver.api import (
        PLOT_CONTENT_TYPES,
        Marker,
        beam_estimate,
        case_title,
        optimise,
        paper_markers,
        render_map_plot,
    )

    req = MapPlotRequest.model_validate(payload)
    result = map_result(req)
    moments = result.axes == "moments"
    markers = []
    if req.mark_optimum:
        opt = optimise(req.case)
        x, y = (opt.m1_Nmm, opt.m2_Nmm) if moments else (opt.tip_back_deg, opt.toe_in_deg)
        markers.append(Marker(f"optimum (IPOPT, {opt.status}): {x:.1f} / {y:.1f}", x, y, "optimum"))
    est = beam_estimate(req.case)
    tb, ti = est.suggested_tip_back_deg, est.suggested_toe_in_deg
    x, y = _to_axes(req, tb, ti) if moments else (tb, ti)
    markers.append(Marker(f"beam theory: {x:.1f} / {y:.1f}", x, y, "beam"))
    markers.extend(paper_markers(result.axes))
    data = render_map_plot(result, markers, fmt=req.format, title=case_title(req.case))
    return data, PLOT_CONTENT_TYPES[req.format]


def _to_axes(req: MapRequest, tb_deg: float, ti_deg: float) -> tuple[float, float]:
    from solver.api import moments_from_angles

    s = req.case.section()
    m = req.case.mechanics
    return moments_from_angles(tb_deg, ti_deg, s.eiy_Nmm2, s.eiz_Nmm2, m.h_tip_mm(), m.h_toe_mm())


def map_plot_job(payload: dict) -> dict:
    """Worker job: the map figure as ``{"content_type", "data_b64"}``."""
    data, content_type = render_map(payload)
    return figures.encoded(data, content_type)
