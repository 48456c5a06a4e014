"""Figures of a simulated protraction: tip, rotation and movement against remodelling step.

Rendered off-screen with matplotlib's Agg canvas (no pyplot, no display, safe in worker
processes and threads). Signs as MODEL.md section 1: tip > 0 = mesial crown tip,
rotation > 0 = mesial-in, mesial > 0 = towards the premolar, extrusion > 0 = occlusal.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import Literal

from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from solver.model.case import Case

PlotFormat = Literal["png", "svg"]

FIG_SIZE_IN = (10.0, 7.5)
"""Figure size, inches; with ``DPI`` the PNG is 1000 x 750 pixels."""
DPI = 100
CONTENT_TYPES: dict[str, str] = {"png": "image/png", "svg": "image/svg+xml"}

STEP_LABEL = "remodelling step"
# (history key, panel title with the sign convention, y-axis label with units)
PANELS: tuple[tuple[str, str, str], ...] = (
    ("tip_deg", "Tip  (+ = mesial crown tip, - = distal)", "tip (deg)"),
    ("rotation_deg", "Rotation  (+ = mesial-in, - = mesial-out)", "rotation (deg)"),
    ("mesial_mm", "Mesial movement  (+ = mesial, towards the premolar)", "mesial movement (mm)"),
    ("extrusion_mm", "Vertical movement  (+ = occlusal / extrusion)", "extrusion (mm)"),
)
WITH_COLOUR = "#1f5fa8"
WITHOUT_COLOUR = "#c0392b"

Row = Mapping[str, float]


def _column(history: Sequence[Row], key: str) -> list[float]:
    return [float(row[key]) for row in history]


def _check_history(history: Sequence[Row], name: str) -> None:
    if not history:
        raise ValueError(f"{name} is empty: nothing to plot")
    needed = {"step", *(key for key, _, _ in PANELS)}
    missing = needed - set(history[0])
    if missing:
        raise ValueError(f"{name} rows lack {', '.join(sorted(missing))}")


def format_value(value: float, digits: int = 2) -> str:
    """``value`` to ``digits`` decimals, without a minus sign on a value that rounds to 0."""
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def with_origin(history: Sequence[Row]) -> list[Row]:
    """``history`` starting at step 0: the molar starts at the origin, untipped and unrotated
    (MODEL.md section 1), so a history sampled from step k > 0 gets that row prepended."""
    rows = list(history)
    if rows and float(rows[0]["step"]) > 0:
        rows.insert(0, {"step": 0, **{key: 0.0 for key, _, _ in PANELS}})
    return rows


def closure_label(closed_at_step: int) -> str:
    """Legend text of the line that marks a space closure (drawn in its run's colour)."""
    return f"space closed: bracket met the loop at step {closed_at_step}"


def bends_label(tip_back_deg: float, toe_in_deg: float) -> str:
    """Legend text of a run with bends."""
    return (
        f"with bends (tip-back {format_value(tip_back_deg)} deg, "
        f"toe-in {format_value(toe_in_deg)} deg)"
    )


def build_figure(
    history: Sequence[Row],
    *,
    label: str = "simulation",
    compare_history: Sequence[Row] | None = None,
    compare_label: str = "without bends",
    title: str | None = None,
    closed_at_step: int | None = None,
    compare_closed_at_step: int | None = None,
    steps_requested: int | None = None,
) -> Figure:
    """A 2 x 2 figure: tip, rotation, mesial and vertical movement against step.

    ``history`` rows carry ``step``, ``tip_deg``, ``rotation_deg``, ``mesial_mm`` and
    ``extrusion_mm``; ``compare_history`` (same shape, e.g. the unbent run) is overlaid
    dashed when given. Both are drawn from step 0 (see ``with_origin``). ``closed_at_step``
    and ``compare_closed_at_step`` (where a run's space closed: the bracket met the loop)
    mark the last step taken with a dotted vertical line; ``steps_requested`` keeps the
    step axis at the length asked for, so a run that stopped early is seen to stop.
    """
    _check_history(history, "history")
    history = with_origin(history)
    if compare_history is not None:
        _check_history(compare_history, "compare_history")
        compare_history = with_origin(compare_history)
    fig = Figure(figsize=FIG_SIZE_IN, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2, sharex=True)
    steps = (
        _column(history, "step")
        + (_column(compare_history, "step") if compare_history is not None else [])
        + ([float(steps_requested)] if steps_requested else [])
    )
    closures = [(closed_at_step, WITH_COLOUR), (compare_closed_at_step, WITHOUT_COLOUR)]
    for ax, (key, panel_title, ylabel) in zip(axes.flat, PANELS, strict=True):
        ax.axhline(0.0, color="#999999", linewidth=0.8, zorder=1)
        unit = ylabel[ylabel.rindex("(") + 1 : -1]
        series = [(history, label, WITH_COLOUR, "-", 3)]
        if compare_history is not None:
            series.append((compare_history, compare_label, WITHOUT_COLOUR, "--", 2))
        for rows, name, colour, style, z in series:
            ys = _column(rows, key)
            ax.plot(
                _column(rows, "step"),
                ys,
                color=colour,
                linewidth=2.0,
                linestyle=style,
                label=name,
                zorder=z,
            )
            ax.annotate(
                f"{format_value(ys[-1])} {unit}",
                xy=(float(rows[-1]["step"]), ys[-1]),
                xytext=(4, 0),
                textcoords="offset points",
                va="center",
                ha="left",
                color=colour,
                fontsize=8.5,
            )
        lo, hi = min(steps), max(steps)
        ax.set_xlim(lo, hi + 0.22 * (hi - lo) if hi > lo else lo + 1.0)
        for at, colour in closures:
            if at is not None:
                ax.axvline(
                    float(at - 1),
                    color=colour,
                    linestyle=":",
                    linewidth=1.5,
                    zorder=2,
                    label=closure_label(at),
                )
        ax.set_title(panel_title, fontsize=10.5)
        ax.set_ylabel(ylabel)
        ax.grid(True, color="#e3e3e3", linewidth=0.6)
    for ax in axes[1]:
        ax.set_xlabel(STEP_LABEL)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncols=min(len(labels), 2), frameon=False
    )
    heading = "Molar movement during protraction"
    fig.suptitle(f"{heading}\n{title}" if title else heading, fontsize=11.5)
    return fig


def figure_bytes(fig: Figure, fmt: PlotFormat = "png") -> bytes:
    """Encode ``fig`` as PNG or SVG (SVG keeps its text as text, so labels are searchable)."""
    if fmt not in CONTENT_TYPES:
        raise ValueError(f"format must be one of {', '.join(CONTENT_TYPES)}, not {fmt!r}")
    buf = io.BytesIO()
    with rc_context({"svg.fonttype": "none", "svg.hashsalt": "loopbend"}):
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=_metadata(fmt))
    return buf.getvalue()


def _metadata(fmt: str) -> dict[str, str | None]:
    # No creation date: the same input gives the same bytes.
    return {"Date": None} if fmt == "svg" else {"Software": "loopbend"}


def render_simulation_plot(
    history: Sequence[Row],
    *,
    fmt: PlotFormat = "png",
    tip_back_deg: float = 0.0,
    toe_in_deg: float = 0.0,
    compare_history: Sequence[Row] | None = None,
    title: str | None = None,
    closed_at_step: int | None = None,
    compare_closed_at_step: int | None = None,
    steps_requested: int | None = None,
) -> bytes:
    """The figure of one run (optionally overlaid with the unbent run) as PNG or SVG bytes;
    ``closed_at_step`` / ``compare_closed_at_step`` mark where a run's space closed."""
    has_bends = tip_back_deg != 0.0 or toe_in_deg != 0.0
    label = bends_label(tip_back_deg, toe_in_deg) if has_bends else "without bends"
    if compare_history is not None and not has_bends:
        label = "this run (no bends)"
    fig = build_figure(
        history,
        label=label,
        compare_history=compare_history,
        title=title,
        closed_at_step=closed_at_step,
        compare_closed_at_step=compare_closed_at_step,
        steps_requested=steps_requested,
    )
    return figure_bytes(fig, fmt)


def case_title(case: Case) -> str:
    """One-line case summary for the figure title."""
    m, b, lp, w = case.mechanics, case.brackets, case.loop, case.wire
    return (
        f"P = {m.protraction_force_N:g} N, mu = {m.friction_coefficient:g}, "
        f"W = {b.molar_bracket_width_mm:g} mm, loop D = {lp.diameter_mm:g} mm at "
        f"a = {lp.distance_from_molar_bracket_mm:g} mm, C0 = {b.interbracket_distance_mm:g} mm, "
        f"wire {w.height_in:g} x {w.width_in:g} in"
    )


__all__ = [
    "CONTENT_TYPES",
    "DPI",
    "FIG_SIZE_IN",
    "PANELS",
    "build_figure",
    "case_title",
    "figure_bytes",
    "format_value",
    "render_simulation_plot",
    "with_origin",
]
