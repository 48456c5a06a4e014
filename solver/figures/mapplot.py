"""Figure of the bend map: where the final tip and rotation vanish over the bends.

One panel over the grid (x: tip-back, y: toe-in; as angles in deg or as the paper's moment
pairs in N mm): the colour is the larger of |final tip| and |final rotation| (deg), the
``tip = 0`` and ``rotation = 0`` contours are drawn and labelled, the region within 1 deg of
upright (both within ``UPRIGHT_DEG``) is shaded, and the optimum (IPOPT), the beam-theory
suggestion and the paper's FE points are marked. Axis titles carry the sign conventions
(MODEL.md 1). Rendered off-screen with matplotlib's Agg canvas, PNG or SVG (text kept as
text).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from solver.figures.plot import DPI, PlotFormat, figure_bytes
from solver.studies.bendmap import UPRIGHT_DEG, BendMap

MAP_FIG_SIZE_IN = (9.0, 7.5)
"""Figure size, inches; at ``DPI`` the PNG is 900 x 750 pixels."""

TIP_COLOUR = "#1f5fa8"
ROTATION_COLOUR = "#c0392b"
UPRIGHT_COLOUR = "#2e8b57"

AXIS_TITLES = {
    "angles": (
        "tip-back bend (deg; + opposes mesial crown tip)",
        "toe-in bend (deg; + opposes mesial-in rotation)",
    ),
    "moments": (
        "tip-back moment pair m1 (N mm; + opposes mesial crown tip)",
        "toe-in moment pair m2 (N mm; + opposes mesial-in rotation)",
    ),
}
TIP_LABEL = "final tip = 0 (tip: + = mesial crown, - = distal)"
ROTATION_LABEL = "final rotation = 0 (rotation: + = mesial-in, - = mesial-out)"
UPRIGHT_LABEL = f"within {UPRIGHT_DEG:g} deg of upright (|tip| and |rotation|)"


@dataclass(frozen=True)
class Marker:
    """A point to mark on the map, in the map's axes (deg or N mm)."""

    label: str
    x: float
    y: float
    style: str  # "optimum", "beam" or "paper"


_STYLES = {
    "optimum": {"marker": "*", "markersize": 16, "color": "#111111", "markeredgecolor": "white"},
    "beam": {"marker": "^", "markersize": 11, "color": "#7d3c98", "markeredgecolor": "white"},
    "paper": {"marker": "s", "markersize": 9, "color": "#d68910", "markeredgecolor": "#333333"},
}


_LIGHT_GREYS = LinearSegmentedColormap.from_list("loopbend_light_greys", ["#ffffff", "#8a8a8a"])

_OFFSETS = {"optimum": (8, -14, "left"), "beam": (-8, 8, "right"), "paper": (7, 6, "left")}
"""Where each kind of marker's label goes (points, points, alignment), so they do not clash."""


def build_map_figure(
    result: BendMap, markers: Sequence[Marker] = (), title: str | None = None
) -> Figure:
    """The map figure (see the module docstring)."""
    if result.axes == "moments":
        xs, ys = result.m1_Nmm, result.m2_Nmm
    else:
        xs, ys = result.tip_back_deg, result.toe_in_deg
    x, y = np.meshgrid(xs, ys, indexing="ij")
    tip, rot = result.tip_deg, result.rotation_deg
    worst = np.fmax(np.abs(tip), np.abs(rot))
    fig = Figure(figsize=MAP_FIG_SIZE_IN, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    handles: list = []
    if len(xs) > 1 and len(ys) > 1:
        top = float(np.nanmax(worst)) if np.isfinite(worst).any() else 1.0
        # light greys, no transparency (no mesh seams), so that the contours stand out
        mesh = ax.pcolormesh(
            x,
            y,
            worst,
            shading="gouraud",
            cmap=_LIGHT_GREYS,
            vmin=0.0,
            vmax=max(top, 1.0),
            rasterized=True,
        )
        bar = fig.colorbar(mesh, ax=ax, shrink=0.85)
        bar.set_label("larger of |final tip| and |final rotation| (deg)")
        upright = np.where(np.isfinite(worst), worst, np.inf)
        if (upright <= UPRIGHT_DEG).any():
            ax.contourf(
                x, y, upright, levels=[-1.0, UPRIGHT_DEG], colors=[UPRIGHT_COLOUR], alpha=0.35
            )
            handles.append(Patch(color=UPRIGHT_COLOUR, alpha=0.35, label=UPRIGHT_LABEL))
        else:
            handles.append(
                Patch(color=UPRIGHT_COLOUR, alpha=0.35, label=UPRIGHT_LABEL + ": none on this grid")
            )
        for values, colour, label, text in (
            (tip, TIP_COLOUR, TIP_LABEL, "tip = 0"),
            (rot, ROTATION_COLOUR, ROTATION_LABEL, "rotation = 0"),
        ):
            finite = values[np.isfinite(values)]
            if finite.size and finite.min() < 0.0 < finite.max():
                lines = ax.contour(x, y, values, levels=[0.0], colors=[colour], linewidths=2.2)
                ax.clabel(lines, fmt={0.0: text}, fontsize=9, inline=True)
                handles.append(Line2D([], [], color=colour, linewidth=2.2, label=label))
            else:
                handles.append(
                    Line2D(
                        [],
                        [],
                        color=colour,
                        linewidth=2.2,
                        label=label + ": not reached on this grid",
                    )
                )
    for m in markers:
        inside = xs[0] <= m.x <= xs[-1] and ys[0] <= m.y <= ys[-1]
        label = m.label if inside else f"{m.label} (outside the grid)"
        style = _STYLES[m.style]
        (line,) = ax.plot([m.x], [m.y], linestyle="none", label=label, zorder=5, **style)
        if not inside:
            line.set_visible(False)
            handles.append(Line2D([], [], linestyle="none", label=label, **style))
        else:
            handles.append(line)
            dx, dy, ha = _OFFSETS[m.style]
            ax.annotate(
                m.label.split(":")[0].split(" (")[0],
                (m.x, m.y),
                xytext=(dx, dy),
                ha=ha,
                textcoords="offset points",
                fontsize=8.5,
                zorder=6,
            )
    ax.set_xlim(xs[0], xs[-1] if xs[-1] > xs[0] else xs[0] + 1.0)
    ax.set_ylim(ys[0], ys[-1] if ys[-1] > ys[0] else ys[0] + 1.0)
    xt, yt = AXIS_TITLES[result.axes]
    ax.set_xlabel(xt)
    ax.set_ylabel(yt)
    ax.legend(handles=handles, loc="upper left", fontsize=8.5, framealpha=0.9)
    heading = (
        f"Final tip and rotation after {result.steps_requested} steps over the bends "
        "(tip + = mesial crown, rotation + = mesial-in)"
    )
    fig.suptitle(f"{heading}\n{title}" if title else heading, fontsize=10.5)
    return fig


def render_map_plot(
    result: BendMap,
    markers: Sequence[Marker] = (),
    *,
    fmt: PlotFormat = "png",
    title: str | None = None,
) -> bytes:
    """The map figure as PNG or SVG bytes."""
    return figure_bytes(build_map_figure(result, markers, title), fmt)


def paper_markers(axes: str) -> list[Marker]:
    """The paper's FE runs (``solver.validation.paper.PAPER_FE_POINTS``) in the map's axes: the
    printed
    angles on an angle map, the applied moment pairs on a moment map."""
    from solver.validation.paper import PAPER_FE_POINTS

    out = []
    for label, tb, ti, m1, m2 in PAPER_FE_POINTS:
        x, y = (m1, m2) if axes == "moments" else (tb, ti)
        unit = "N mm" if axes == "moments" else "deg"
        out.append(Marker(f"{label}: {x:g} / {y:g} {unit}", x, y, "paper"))
    return out
