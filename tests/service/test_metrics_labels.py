"""/metrics labels the page, the docs and their files by route, not as ``<unmatched>``."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings


def _count(text: str, route: str, status: str = "200") -> float:
    for line in text.splitlines():
        if (
            line.startswith("loopbend_http_requests_total{")
            and f'route="{route}"' in line
            and f'status="{status}"' in line
            and 'method="GET"' in line
        ):
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def test_metrics_label_the_page_the_docs_and_their_files():
    client = TestClient(create_app(Settings()))  # no solver work: no pool needed
    routes = {
        "/": "/",
        "/static/app.js": "/static/{name}",
        "/static/app.css": "/static/{name}",
        "/docs": "/docs",
        "/redoc": "/redoc",
        "/openapi.json": "/openapi.json",
        "/static-docs/swagger-ui.css": "/static-docs/{path}",
        "/static-docs/redoc.standalone.js": "/static-docs/{path}",
    }
    before = client.get("/metrics").text
    for path in routes:
        assert client.get(path).status_code == 200, path
    assert client.get("/no-such-page").status_code == 404
    after = client.get("/metrics").text
    for path, route in routes.items():
        assert _count(after, route) > _count(before, route), (path, route)
    assert _count(after, "<unmatched>") == _count(before, "<unmatched>")  # no 200 unlabelled
    assert _count(after, "<unmatched>", "404") == _count(before, "<unmatched>", "404") + 1
