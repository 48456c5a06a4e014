"""solver.figures.plot: the figures decode, have the right size, are not blank and carry their
labels."""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image

from solver.figures.plot import (
    DPI,
    FIG_SIZE_IN,
    PANELS,
    STEP_LABEL,
    case_title,
    format_value,
    render_simulation_plot,
    with_origin,
)
from solver.model.case import Case

SVG = "{http://www.w3.org/2000/svg}"
WIDTH_PX, HEIGHT_PX = round(FIG_SIZE_IN[0] * DPI), round(FIG_SIZE_IN[1] * DPI)


def _history(scale: float, n: int = 151) -> list[dict[str, float]]:
    rows = []
    for i in range(n):
        s = 10 * i
        rows.append(
            {
                "step": s,
                "tip_deg": scale * 8.0 * (1 - math.exp(-s / 200)),
                "rotation_deg": scale * 3.0 * (1 - math.exp(-s / 300)),
                "mesial_mm": 4.6 * s / 1500,
                "extrusion_mm": -scale * 0.1 * s / 1500,
                "buccal_mm": 0.0,
            }
        )
    return rows


UNBENT = _history(1.0)
BENT = _history(0.1)


def _png(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = Image.open(io.BytesIO(data))
    assert image.format == "PNG"
    return np.asarray(image.convert("RGB"), dtype=float)


def _svg_texts(data: bytes) -> list[str]:
    root = ET.fromstring(data)
    assert root.tag == f"{SVG}svg"
    return ["".join(t.itertext()) for t in root.iter(f"{SVG}text")]


def _colour_pixels(pixels: np.ndarray, rgb: tuple[int, int, int], tol: float = 40.0) -> int:
    return int((np.abs(pixels - np.array(rgb, dtype=float)).sum(axis=2) < tol).sum())


def test_png_decodes_to_the_figure_size_and_is_not_blank():
    pixels = _png(render_simulation_plot(BENT, tip_back_deg=9.0, toe_in_deg=4.0))
    assert pixels.shape == (HEIGHT_PX, WIDTH_PX, 3)
    assert pixels.std() > 10.0, "image is (nearly) one colour"
    assert (pixels.sum(axis=2) < 200).mean() > 0.005, "no dark ink (text, axes) drawn"


def test_png_compare_overlays_a_second_series():
    blue, red = (0x1F, 0x5F, 0xA8), (0xC0, 0x39, 0x2B)
    alone = _png(render_simulation_plot(BENT, tip_back_deg=9.0, toe_in_deg=4.0))
    both = _png(
        render_simulation_plot(BENT, tip_back_deg=9.0, toe_in_deg=4.0, compare_history=UNBENT)
    )
    assert _colour_pixels(alone, blue) > 500
    assert _colour_pixels(alone, red) < 50
    assert _colour_pixels(both, red) > 500, "the unbent run is not drawn"


def test_svg_parses_and_names_every_axis_with_units_and_signs():
    data = render_simulation_plot(
        BENT,
        fmt="svg",
        tip_back_deg=9.0,
        toe_in_deg=4.0,
        compare_history=UNBENT,
        title=case_title(Case()),
    )
    texts = _svg_texts(data)
    assert STEP_LABEL in texts
    for _, title, ylabel in PANELS:
        assert ylabel in texts
        assert title in texts
    assert "tip (deg)" in texts and "rotation (deg)" in texts
    assert "extrusion (mm)" in texts and "mesial movement (mm)" in texts
    joined = "\n".join(texts)
    assert "+ = mesial crown tip" in joined
    assert "+ = mesial-in" in joined
    assert "+ = occlusal" in joined
    assert "with bends (tip-back 9.00 deg, toe-in 4.00 deg)" in texts
    assert "without bends" in texts
    assert "P = 2 N, mu = 0.15" in joined
    root = ET.fromstring(data)
    assert root.attrib["width"] == f"{FIG_SIZE_IN[0] * 72:g}pt"


def test_svg_without_compare_has_no_unbent_legend():
    texts = _svg_texts(render_simulation_plot(BENT, fmt="svg", tip_back_deg=9.0, toe_in_deg=0.0))
    assert "without bends" not in texts
    assert any(t.startswith("with bends") for t in texts)


def test_final_values_are_annotated():
    texts = _svg_texts(render_simulation_plot(UNBENT, fmt="svg"))
    final_tip = UNBENT[-1]["tip_deg"]
    assert f"{format_value(final_tip)} deg" in texts
    assert "without bends" in texts  # a run without bends is labelled as such


def test_same_input_same_bytes():
    assert render_simulation_plot(BENT, fmt="svg") == render_simulation_plot(BENT, fmt="svg")


def test_rejects_unknown_format_and_bad_history():
    with pytest.raises(ValueError, match="format"):
        render_simulation_plot(BENT, fmt="gif")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="empty"):
        render_simulation_plot([])
    with pytest.raises(ValueError, match="tip_deg"):
        render_simulation_plot([{"step": 0}])


def test_values_that_round_to_zero_have_no_minus_sign():
    assert format_value(-0.001) == "0.00"
    assert format_value(-0.006) == "-0.01"
    assert format_value(2.345, 1) == "2.3"
    texts = _svg_texts(
        render_simulation_plot(
            [
                {
                    "step": 10,
                    "tip_deg": -1e-4,
                    "rotation_deg": 0.0,
                    "mesial_mm": 0.1,
                    "extrusion_mm": 0.0,
                }
            ],
            fmt="svg",
        )
    )
    assert "0.00 deg" in texts and "-0.00 deg" not in texts


def test_curves_start_at_the_origin():
    rows = with_origin(
        [{"step": 5, "tip_deg": 1.0, "rotation_deg": 1.0, "mesial_mm": 0.1, "extrusion_mm": 0.0}]
    )
    assert rows[0] == {
        "step": 0,
        "tip_deg": 0.0,
        "rotation_deg": 0.0,
        "mesial_mm": 0.0,
        "extrusion_mm": 0.0,
    }
    assert len(with_origin(rows)) == 2
