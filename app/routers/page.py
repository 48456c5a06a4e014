"""GET /: the planning page, and its script and style sheet (all served locally)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, HTTPException
from fastapi.responses import HTMLResponse, Response

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
ASSETS: dict[str, str] = {
    "app.js": "text/javascript; charset=utf-8",
    "app.css": "text/css; charset=utf-8",
}

router = APIRouter(tags=["planning page"])


def _read(name: str) -> bytes:
    return (STATIC_DIR / name).read_bytes()


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
def index() -> HTMLResponse:
    """The planning page: case form, Estimate / Simulate / Find optimal bends, plots."""
    return HTMLResponse(_read("index.html"), headers={"cache-control": "no-cache"})


@router.get("/static/{name}", include_in_schema=False)
def asset(name: str) -> Response:
    """The page's own script and style sheet (a fixed list; nothing else is served)."""
    if name not in ASSETS:
        raise HTTPException(status_code=404, detail=f"no such asset: {name}")
    return Response(_read(name), media_type=ASSETS[name], headers={"cache-control": "no-cache"})
