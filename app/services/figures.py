"""Figures between the solver workers and the routes: a worker job answers the image as
``{"content_type", "data_b64"}`` (JSON-able, picklable), the route answers its bytes."""

from __future__ import annotations

import base64
from typing import Any

from fastapi.responses import Response

CONTENT: dict[str, Any] = {
    "image/png": {"schema": {"type": "string", "format": "binary"}},
    "image/svg+xml": {"schema": {"type": "string"}},
}
"""The OpenAPI ``content`` of a figure route's 200 answer."""


def encoded(data: bytes, content_type: str) -> dict:
    """The worker job's answer for an image."""
    return {"content_type": content_type, "data_b64": base64.b64encode(data).decode("ascii")}


def response(result: dict) -> Response:
    """The route's answer for a worker job's image: its bytes, never cached."""
    return Response(
        content=base64.b64decode(result["data_b64"]),
        media_type=result["content_type"],
        headers={"cache-control": "no-store"},
    )
