"""/docs and /redoc in headless Chromium: on a clinic intranet nothing may leave the machine.

The app is served by uvicorn on 127.0.0.1, and Chromium reaches it under an intranet-style
host name (``--host-resolver-rules``), so that nothing is excused for being "localhost".
Every request the pages make is logged; a request to any other host is aborted and fails
the test. Needs Debian's /usr/bin/chromium and the playwright package, else skipped.
"""

from __future__ import annotations

from urllib.parse import urlsplit

import pytest

from tests.service.browser import CHROMIUM, CHROMIUM_ARGS, served_app, sync_playwright_or_skip

INTRANET_HOST = "loopbend.clinic.test"
READY = {"/docs": ".swagger-ui .info .title", "/redoc": ".api-content h1"}


@pytest.fixture(scope="module")
def docs_origin():
    with served_app(LOOPBEND_SOLVER_PROCESSES="1") as port:
        yield f"http://{INTRANET_HOST}:{port}"


@pytest.fixture(scope="module")
def browser():
    sync_playwright = sync_playwright_or_skip()
    rules = f"--host-resolver-rules=MAP {INTRANET_HOST} 127.0.0.1"
    with sync_playwright() as pw:
        chromium = pw.chromium.launch(
            executable_path=str(CHROMIUM), args=[*CHROMIUM_ARGS, rules], headless=True
        )
        try:
            yield chromium
        finally:
            chromium.close()


def _open(browser, url: str, ready: str):
    """Load ``url``; return (the page, every URL requested, those aborted as foreign)."""
    context = browser.new_context()
    requested: list[str] = []
    foreign: list[str] = []

    def route(r) -> None:
        url_ = r.request.url
        requested.append(url_)
        if url_.startswith(("data:", "blob:")) or urlsplit(url_).hostname == INTRANET_HOST:
            r.continue_()
        else:
            foreign.append(url_)
            r.abort()

    context.route("**/*", route)
    page = context.new_page()
    page.goto(url)
    page.wait_for_selector(ready, timeout=60_000)
    page.wait_for_load_state("networkidle")
    page.wait_for_timeout(500)  # late images (a footer logo) load after the first paint
    return page, requested, foreign


@pytest.mark.slow
@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_docs_pages_request_nothing_from_another_host(browser, docs_origin, path):
    page, requested, foreign = _open(browser, f"{docs_origin}{path}", READY[path])
    try:
        assert any(u.endswith("/openapi.json") for u in requested), requested
        assert foreign == [], f"{path} called out to {foreign}"
    finally:
        page.context.close()


@pytest.mark.slow
def test_swagger_ui_runs_without_the_online_validator(browser, docs_origin):
    page, _, _ = _open(browser, f"{docs_origin}/docs", READY["/docs"])
    try:
        assert page.evaluate("() => ui.getConfigs().validatorUrl") is None
    finally:
        page.context.close()


def test_docs_are_served_to_call_nothing_else(client):
    """Without a browser: the pages pin themselves to this origin, Swagger UI has no online
    validator, and the ReDoc bundle the app serves names no CDN."""
    for path in ("/docs", "/redoc"):
        policy = client.get(path).headers["content-security-policy"]
        assert "default-src 'self'" in policy and "connect-src 'self'" in policy, policy
    assert '"validatorUrl": null' in client.get("/docs").text
    redoc = client.get("/static-docs/redoc.standalone.js")
    assert redoc.status_code == 200 and "cdn.redoc.ly" not in redoc.text
