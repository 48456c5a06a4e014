"""POST /v1/simulate/plot and `loopbend plot`: decoded images with the right content."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from solver.figures.plot import DPI, FIG_SIZE_IN, PANELS, STEP_LABEL, bends_label, format_value

SVG = "{http://www.w3.org/2000/svg}"
SIZE_PX = (round(FIG_SIZE_IN[0] * DPI), round(FIG_SIZE_IN[1] * DPI))  # (width, height)
BODILY = {"tip_back_deg": 11.5, "toe_in_deg": 9.9}


def _png_pixels(data: bytes) -> np.ndarray:
    image = Image.open(io.BytesIO(data))
    assert image.format == "PNG"
    assert image.size == SIZE_PX
    pixels = np.asarray(image.convert("RGB"), dtype=float)
    assert pixels.std() > 10.0, "blank image"
    return pixels


def _svg_texts(data: bytes) -> list[str]:
    root = ET.fromstring(data)
    assert root.tag == f"{SVG}svg"
    return ["".join(t.itertext()) for t in root.iter(f"{SVG}text")]


def _red_pixels(pixels: np.ndarray) -> int:  # the dashed unbent run is drawn in #c0392b
    return int((np.abs(pixels - np.array([0xC0, 0x39, 0x2B])).sum(axis=2) < 40).sum())


def test_plot_job_is_registered_with_the_workers():
    from app.services.jobs import JOBS
    from app.services.plot import plot_job

    assert "plot" in JOBS, "app.services.jobs.JOBS lacks 'plot' (app.services.plot.plot_job)"
    result = JOBS["plot"]({"case": {"steps": 20}, "format": "svg"})
    assert result["content_type"] == "image/svg+xml"
    assert result == plot_job({"case": {"steps": 20}, "format": "svg"})


def test_png_is_an_image_of_the_figure_size(client):
    r = client.post("/v1/simulate/plot", json={"bends": BODILY, "history_every": 10})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"
    pixels = _png_pixels(r.content)
    assert _red_pixels(pixels) < 50, "no overlay was asked for"


def test_png_compare_overlays_the_unbent_run(client):
    body = {"bends": BODILY, "history_every": 10, "compare_without_bends": True}
    r = client.post("/v1/simulate/plot", json=body)
    assert r.status_code == 200, r.text
    assert _red_pixels(_png_pixels(r.content)) > 500


def test_svg_carries_axis_labels_signs_legend_and_the_simulated_values(client):
    body = {"bends": BODILY, "history_every": 10, "compare_without_bends": True, "format": "svg"}
    r = client.post("/v1/simulate/plot", json=body)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("image/svg+xml")
    texts = _svg_texts(r.content)
    assert STEP_LABEL in texts
    for _, title, ylabel in PANELS:
        assert ylabel in texts, ylabel
        assert title in texts, title
    assert "with bends (tip-back 11.50 deg, toe-in 9.90 deg)" in texts
    assert "without bends" in texts
    # the plotted end values are /v1/simulate's for the same body, with and without bends
    sim = client.post("/v1/simulate", json={"bends": BODILY, "history_every": 10}).json()
    plain = client.post("/v1/simulate", json={"history_every": 10}).json()
    for run in (sim, plain):
        final = run["final"]
        assert f"{format_value(final['tip_deg'])} deg" in texts
        assert f"{format_value(final['rotation_deg'])} deg" in texts
        assert f"{format_value(final['mesial_mm'])} mm" in texts


def test_bends_as_moment_pairs_are_labelled_as_angles(client):
    body = {"bends": {"m1_Nmm": 200.0, "m2_Nmm": 60.0}, "history_every": 50, "format": "svg"}
    r = client.post("/v1/simulate/plot", json=body)
    assert r.status_code == 200, r.text
    bends = client.post("/v1/simulate", json={k: v for k, v in body.items() if k != "format"})
    b = bends.json()["bends"]
    label = bends_label(b["tip_back_deg"], b["toe_in_deg"])
    assert label in _svg_texts(r.content)


def test_case_is_named_in_the_title(client):
    body = {
        "case": {"mechanics": {"protraction_force_N": 1.5}},
        "format": "svg",
        "history_every": 50,
    }
    texts = _svg_texts(client.post("/v1/simulate/plot", json=body).content)
    assert any("P = 1.5 N" in t for t in texts)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (
            {"case": {"mechanics": {"protraction_force_N": -1}}},
            "case.mechanics.protraction_force_N",
        ),
        ({"format": "gif"}, "format"),
        ({"compare_without_bends": "yes"}, "compare_without_bends"),
    ],
)
def test_invalid_bodies_answer_json_errors_naming_the_field(client, body, field):
    r = client.post("/v1/simulate/plot", json=body)
    assert r.status_code == 422
    assert r.headers["content-type"].startswith("application/json")
    err = r.json()
    assert err["error"] == "validation_error"
    assert field in [d["field"] for d in err["details"]]


@pytest.mark.parametrize("fmt,media_type", [("png", "image/png"), ("svg", "image/svg+xml")])
def test_plot_routes_are_documented_one_image_type_each(client, fmt, media_type):
    paths = client.app.openapi()["paths"]
    assert "/v1/simulate/plot" not in paths  # still served, but two image types on one answer
    op = paths[f"/v1/simulate/plot/{fmt}"]["post"]
    content = op["responses"]["200"]["content"]
    assert set(content) == {media_type, "application/octet-stream"}
    schema = op["requestBody"]["content"]["application/json"]["schema"]
    assert "PlotRequest" in schema.get("$ref", "")


def test_plot_route_per_format_answers_its_type(client):
    body = {"history_every": 50, "case": {"steps": 100}}
    png = client.post("/v1/simulate/plot/png", json=body)
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    _png_pixels(png.content)
    svg = client.post("/v1/simulate/plot/svg", json=body)
    assert svg.status_code == 200 and svg.headers["content-type"].startswith("image/svg+xml")
    assert "tip (deg)" in _svg_texts(svg.content)
    octet = client.post(
        "/v1/simulate/plot/png", json=body, headers={"accept": "application/octet-stream"}
    )
    assert octet.headers["content-type"] == "application/octet-stream"
    assert octet.content[:8] == png.content[:8] == b"\x89PNG\r\n\x1a\n"
    clash = client.post("/v1/simulate/plot/png", json={**body, "format": "svg"})
    assert clash.status_code == 422 and clash.json()["details"][0]["field"] == "format"
    same = client.post("/v1/simulate/plot/svg", json={**body, "format": "svg"})
    assert same.status_code == 200


def test_cli_plot_writes_png(tmp_path, capsys):
    out = tmp_path / "plot.png"
    assert (
        main(
            [
                "plot",
                "--out",
                str(out),
                "--bends",
                "11.5",
                "9.9",
                "--compare-without-bends",
                "--steps",
                "300",
            ]
        )
        == 0
    )
    assert "wrote" in capsys.readouterr().out
    assert _red_pixels(_png_pixels(out.read_bytes())) > 500


def test_cli_plot_writes_svg_by_suffix_or_flag(tmp_path):
    out = tmp_path / "plot.svg"
    assert main(["plot", "--out", str(out), "--steps", "300", "--friction", "0.3"]) == 0
    texts = _svg_texts(out.read_bytes())
    assert "tip (deg)" in texts and "mu = 0.3" in " ".join(texts)
    other = tmp_path / "figure.SVG"
    assert main(["plot", "--out", str(other), "--format", "svg", "--steps", "50"]) == 0
    assert "rotation (deg)" in _svg_texts(other.read_bytes())
    unknown = tmp_path / "figure.img"
    assert main(["plot", "--out", str(unknown), "--format", "svg", "--steps", "50"]) == 2
    assert not unknown.exists()


def test_cli_plot_rejects_a_bad_case(tmp_path, capsys):
    out = tmp_path / "bad.png"
    assert main(["plot", "--out", str(out), "--force-N", "-1"]) == 2
    assert "protraction_force_N" in capsys.readouterr().err
    assert not out.exists()
