"""The planning page at /: served offline, and driven end to end in headless Chromium.

The browser test starts the app with uvicorn on a free 127.0.0.1 port, loads /, enters a
negative force (expects the message beside the force field), then clicks "Find optimal
bends" and checks the angles shown against /v1/optimise for the same body. It needs
Debian's /usr/bin/chromium and the playwright package (driving that binary; no browser
download); without either it is reported as skipped with the reason.
"""

from __future__ import annotations

import json
import os
import re

import httpx
import pytest

from solver.figures.plot import format_value
from solver.model.case import DEFAULT_CASE, Case
from tests.service.browser import CHROMIUM, CHROMIUM_ARGS, served_app, sync_playwright_or_skip

SCREENSHOT_ENV = "LOOPBEND_SCREENSHOT"
"""Set to a path (e.g. docs/page.png) to keep the page screenshot the test takes."""
EXTERNAL = re.compile(r"""(?:src|href|url)\s*[=(]\s*["']?(?:https?:)?//""", re.I)
SOLVE_TIMEOUT_MS = 180_000

FORM_FIELDS = [  # (input id, dotted field the API names in its errors)
    ("force", "case.mechanics.protraction_force_N"),
    ("friction", "case.mechanics.friction_coefficient"),
    ("bracket-width", "case.brackets.molar_bracket_width_mm"),
    ("loop-diameter", "case.loop.diameter_mm"),
    ("loop-distance", "case.loop.distance_from_molar_bracket_mm"),
    ("interbracket", "case.brackets.interbracket_distance_mm"),
    ("wire", "case.wire.height_in"),
    ("steps", "case.steps"),
    ("tip-back", "bends.tip_back_deg"),
    ("toe-in", "bends.toe_in_deg"),
]


# --------------------------------------------------------------------- without a browser


def test_page_is_served_with_local_assets_only(client):
    r = client.get("/")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    html = r.text
    assert not EXTERNAL.search(html), EXTERNAL.search(html)
    assets = re.findall(r"""(?:src|href)=["']([^"']+)["']""", html)
    assert "/static/app.js" in assets and "/static/app.css" in assets
    assert "/docs" in assets
    for asset in assets:
        assert asset.startswith("/"), asset
        answer = client.get(asset)
        assert answer.status_code == 200, asset
        if asset.startswith("/static/"):
            assert not EXTERNAL.search(answer.text), (asset, EXTERNAL.search(answer.text))
    for label in ("Estimate", "Simulate", "Find optimal bends"):
        assert f">{label}</button>" in html


def test_page_has_an_input_for_every_main_parameter(client):
    html = client.get("/").text
    for input_id, field in FORM_FIELDS:
        assert f'id="{input_id}"' in html, input_id
        assert re.search(rf'data-field="[^"]*\b{re.escape(field)}\b', html), field
        assert f'id="{input_id}-error"' in html, f"no error slot beside {input_id}"


def test_unknown_static_asset_is_404_json(client):
    r = client.get("/static/secret.py")
    assert r.status_code == 404
    assert r.json()["error"] == "not_found"


def test_js_and_css_content_types(client):
    assert client.get("/static/app.js").headers["content-type"].startswith("text/javascript")
    assert client.get("/static/app.css").headers["content-type"].startswith("text/css")


# --------------------------------------------------------------------- with a browser


@pytest.fixture(scope="module")
def live_server():
    with served_app(LOOPBEND_SOLVER_PROCESSES="1", LOOPBEND_REQUEST_TIMEOUT_S="120") as port:
        yield f"http://127.0.0.1:{port}"


@pytest.fixture(scope="module")
def browser_context(tmp_path_factory):
    sync_playwright = sync_playwright_or_skip()
    profile = tmp_path_factory.mktemp("chromium-profile")  # a fresh --user-data-dir
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1400, "height": 1000},
        )
        try:
            yield context
        finally:
            context.close()


@pytest.fixture()
def page(browser_context, live_server):
    pg = browser_context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.goto(f"{live_server}/")
    pg.wait_for_selector("body[data-state=ready]")
    yield pg
    pg.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


def _wait_done(pg) -> str:
    pg.wait_for_selector("body[data-state=done], body[data-state=error]", timeout=SOLVE_TIMEOUT_MS)
    return pg.get_attribute("body", "data-state")


@pytest.mark.slow
def test_browser_negative_force_is_reported_beside_the_force_field(page):
    page.fill("#force", "-1")
    page.click("#btn-optimise")
    assert _wait_done(page) == "error"
    message = page.text_content("#force-error").strip()
    assert "greater than 0" in message, message
    box = page.locator(".field", has=page.locator("#force"))
    assert box.get_attribute("data-field") == "case.mechanics.protraction_force_N"
    assert "invalid" in box.get_attribute("class")
    assert page.locator("#force-error").is_visible()
    # beside the field: directly under the force input, inside the same field box
    field_box = page.locator("#force").bounding_box()
    error_box = page.locator("#force-error").bounding_box()
    assert 0 <= error_box["y"] - (field_box["y"] + field_box["height"]) < 30
    # no other field is blamed
    others = page.eval_on_selector_all(
        ".field-error", "els => els.filter(e => e.textContent.trim()).map(e => e.id)"
    )
    assert others == ["force-error"]
    # fixing the entry clears the message
    page.fill("#force", "2")
    assert page.text_content("#force-error").strip() == ""


@pytest.mark.slow
def test_browser_empty_entry_is_reported_without_a_request(page):
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url) if "/v1/" in r.url else None)
    page.fill("#loop-diameter", "")
    page.click("#btn-estimate")
    assert _wait_done(page) == "error"
    assert "Enter a number" in page.text_content("#loop-diameter-error")
    assert requests == []


@pytest.mark.slow
def test_browser_find_optimal_bends_matches_the_api(page, live_server, tmp_path):
    with page.expect_request(lambda r: r.url.endswith("/v1/optimise")) as sent:
        page.click("#btn-optimise")
    body = json.loads(sent.value.post_data)
    assert Case.model_validate(body["case"]) == DEFAULT_CASE, "page defaults != the paper's case"
    assert _wait_done(page) == "done", page.text_content("#form-error")
    page.wait_for_function(
        "() => { const i = document.getElementById('plot'); "
        "return i.complete && i.naturalWidth > 0; }",
        timeout=SOLVE_TIMEOUT_MS,
    )

    api = httpx.post(f"{live_server}/v1/optimise", json=body, timeout=SOLVE_TIMEOUT_MS / 1000)
    assert api.status_code == 200, api.text
    bends = api.json()["bends"]
    for element, key in (("#opt-tip-back", "tip_back_deg"), ("#opt-toe-in", "toe_in_deg")):
        shown = page.text_content(element).strip()
        assert shown == f"{format_value(bends[key])} deg", (element, shown, bends[key])
        raw = float(page.get_attribute(element, "data-value"))
        assert raw == pytest.approx(bends[key], abs=1e-6), (element, raw, bends[key])
    # the bend inputs now hold the optimum, ready for "Simulate"
    assert float(page.input_value("#tip-back")) == pytest.approx(bends["tip_back_deg"], abs=0.006)
    assert float(page.input_value("#toe-in")) == pytest.approx(bends["toe_in_deg"], abs=0.006)
    # the plot is the server's PNG, decoded by the browser at its full size
    natural = page.eval_on_selector("#plot", "i => [i.naturalWidth, i.naturalHeight]")
    assert natural == [1000, 750]
    # under "Find optimal bends": the bend map, the server's /v1/map/plot PNG
    page.wait_for_function(
        "() => { const i = document.getElementById('map-plot'); "
        "return i.complete && i.naturalWidth > 0; }",
        timeout=SOLVE_TIMEOUT_MS,
    )
    natural = page.eval_on_selector("#map-plot", "i => [i.naturalWidth, i.naturalHeight]")
    assert natural == [900, 750]
    assert page.locator("#map-figure").is_visible()
    tip_row = page.locator("#optimise-table tr", has_text="Tip").first.text_content()
    assert "deg" in tip_row
    shot = os.environ.get(SCREENSHOT_ENV) or str(tmp_path / "page.png")
    page.screenshot(path=shot, full_page=True)
    assert os.path.getsize(shot) > 10_000


@pytest.mark.slow
def test_browser_estimate_shows_beam_theory_numbers(page, live_server):
    page.fill("#interbracket", "11.5")
    page.click("#btn-estimate")
    assert _wait_done(page) == "done"
    table = page.text_content("#estimate-table")
    api = httpx.post(
        f"{live_server}/v1/beam", json={"case": {"brackets": {"interbracket_distance_mm": 11.5}}}
    ).json()
    assert f"{format_value(api['tip_deg'])} deg" in table  # 8.90 deg, the paper's figure
    assert f"{format_value(api['rotation_deg'])} deg" in table


@pytest.mark.slow
def test_browser_simulate_shows_final_values_and_plot(page, live_server):
    page.fill("#tip-back", "10")
    page.fill("#toe-in", "8")
    with page.expect_request(lambda r: r.url.endswith("/v1/simulate")) as sent:
        page.click("#btn-simulate")
    body = json.loads(sent.value.post_data)
    assert body["bends"] == {"tip_back_deg": 10, "toe_in_deg": 8}
    assert _wait_done(page) == "done", page.text_content("#form-error")
    api = httpx.post(f"{live_server}/v1/simulate", json=body, timeout=60).json()
    table = page.text_content("#simulate-table")
    assert f"{format_value(api['final']['tip_deg'])} deg" in table
    assert f"{format_value(api['final']['rotation_deg'])} deg" in table
    assert f"{format_value(api['final']['mesial_mm'])} mm" in table
    page.wait_for_function(
        "() => { const i = document.getElementById('plot'); "
        "return i.complete && i.naturalWidth === 1000; }",
        timeout=SOLVE_TIMEOUT_MS,
    )


@pytest.mark.slow
def test_browser_errors_land_beside_bend_and_cross_field_inputs(page):
    page.fill("#tip-back", "100")
    page.fill("#loop-distance", "2")  # the loop would overlap the molar bracket
    page.click("#btn-simulate")
    assert _wait_done(page) == "error"
    assert "45" in page.text_content("#tip-back-error")
    assert page.text_content("#toe-in-error").strip() == ""
    assert "molar bracket" in page.text_content("#loop-distance-error")
    blamed = page.eval_on_selector_all(
        ".field-error", "els => els.filter(e => e.textContent.trim()).map(e => e.id)"
    )
    assert sorted(blamed) == ["loop-distance-error", "tip-back-error"]


@pytest.mark.slow
def test_browser_optimise_that_closes_the_space_says_so(page, live_server):
    # the report's case: the loop 4 mm (centre to centre) from the molar bracket
    page.fill("#loop-distance", "4")
    page.fill("#force", "1.5")
    page.fill("#friction", "0.25")
    page.select_option("#wire", "0.019x0.025")
    with page.expect_request(lambda r: r.url.endswith("/v1/optimise")) as sent:
        page.click("#btn-optimise")
    assert _wait_done(page) == "done", page.text_content("#form-error")
    body = json.loads(sent.value.post_data)
    api = httpx.post(f"{live_server}/v1/optimise", json=body, timeout=SOLVE_TIMEOUT_MS / 1000)
    closed_at = api.json()["closed_at_step"]
    assert closed_at is not None
    assert page.locator("#warnings").is_visible()
    assert f"step {closed_at} of 1500" in page.text_content("#warnings")
    table = " ".join(page.text_content("#optimise-table").split())
    assert f"closed at step {closed_at}" in table
    assert "warn" in page.get_attribute("#optimise-solver", "class")
