"""The bend-map figure (solver.figures.mapplot): what it draws when the grid misses a contour."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from solver.figures.mapplot import Marker, render_map_plot
from solver.model.case import Case
from solver.studies.bendmap import bend_map

SVG = "{http://www.w3.org/2000/svg}"


def _texts(data: bytes) -> str:
    return " | ".join("".join(t.itertext()) for t in ET.fromstring(data).iter(f"{SVG}text"))


def test_a_grid_without_zero_crossings_says_so_and_marks_outside_points():
    m = bend_map(Case.model_validate({"steps": 200}), (0.0, 4.0, 1.0), (0.0, 2.0, 1.0))
    data = render_map_plot(m, [Marker("far away", 20.0, 20.0, "optimum")], fmt="svg")
    texts = _texts(data)
    assert "final tip = 0" in texts and "not reached on this grid" in texts
    assert "none on this grid" in texts
    assert "far away (outside the grid)" in texts


def test_a_single_row_grid_still_draws():
    m = bend_map(Case.model_validate({"steps": 50}), (0.0, 10.0, 5.0), (3.0, 3.0, 1.0))
    data = render_map_plot(m, [], fmt="png")
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
