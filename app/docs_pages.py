"""The API documentation pages, /docs (Swagger UI) and /redoc (ReDoc), fully offline.

Their scripts and styles are the copies shipped in the ``fastapi-offline`` package, served
by the app under ``/static-docs``. Nothing on these pages may reach another host (a clinic
intranet has none): Swagger UI runs without its online validator (``validatorUrl`` null),
ReDoc's footer logo, which the bundle loads from a CDN, is replaced by an inline image,
and both pages carry a Content-Security-Policy that allows this origin only.
"""

from __future__ import annotations

from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.types import Scope

STATIC_URL = "/static-docs"
ASSET_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
REDOC_JS = "redoc.standalone.js"
REDOC_CDN_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
INLINE_BLANK_IMAGE = (
    "data:image/svg+xml,%3Csvg xmlns='http://www.w3.org/2000/svg' width='1' height='1'/%3E"
)
SWAGGER_PARAMETERS = {
    "validatorUrl": None,
    "deepLinking": True,
    "showExtensions": True,
    "showCommonExtensions": True,
}
CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; font-src 'self' data:; worker-src 'self' blob:; "
    "connect-src 'self'; frame-ancestors 'self'"
)


class _DocsAssets(StaticFiles):
    """The package's doc assets; ReDoc's bundle with its CDN logo replaced."""

    def __init__(self) -> None:
        super().__init__(directory=ASSET_DIR)
        text = (ASSET_DIR / REDOC_JS).read_text(encoding="utf-8")
        self._redoc = text.replace(REDOC_CDN_LOGO, INLINE_BLANK_IMAGE).encode("utf-8")

    async def get_response(self, path: str, scope: Scope) -> Response:
        if path == REDOC_JS:
            return Response(self._redoc, media_type="text/javascript; charset=utf-8")
        return await super().get_response(path, scope)


def _page(response: HTMLResponse) -> HTMLResponse:
    response.headers["content-security-policy"] = CONTENT_SECURITY_POLICY
    return response


def install(app: FastAPI) -> None:
    """Mount the assets and add GET /docs and GET /redoc (not in the OpenAPI document)."""
    app.mount(STATIC_URL, _DocsAssets(), name="static-docs")
    favicon = f"{STATIC_URL}/favicon.png"

    @app.get("/docs", include_in_schema=False)
    def swagger_ui(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _page(
            get_swagger_ui_html(
                openapi_url=f"{root}{app.openapi_url}",
                title=f"{app.title} - Swagger UI",
                swagger_js_url=f"{root}{STATIC_URL}/swagger-ui-bundle.js",
                swagger_css_url=f"{root}{STATIC_URL}/swagger-ui.css",
                swagger_favicon_url=f"{root}{favicon}",
                swagger_ui_parameters=SWAGGER_PARAMETERS,
            )
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _page(
            get_redoc_html(
                openapi_url=f"{root}{app.openapi_url}",
                title=f"{app.title} - ReDoc",
                redoc_js_url=f"{root}{STATIC_URL}/{REDOC_JS}",
                redoc_favicon_url=f"{root}{favicon}",
                with_google_fonts=False,
            )
        )
