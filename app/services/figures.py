"""Figures between the solver workers and the routes: a worker job answers the image as
``{"content_type", "data_b64"}`` (JSON-able, picklable), the route answers its bytes."""

from __future__ import annotations

import base64
from typing import Any

from fastapi.responses import Response

from app.errors import field_error

CONTENT: dict[str, Any] = {
    "image/png": {"schema": {"type": "string", "format": "binary"}},
    "image/svg+xml": {"schema": {"type": "string"}},
}
"""The OpenAPI ``content`` of a figure route's 200 answer (the route with ``format``)."""

FORMATS = {"png": "image/png", "svg": "image/svg+xml"}
"""Image format -> its media type (one route per format: one media type per answer)."""


OCTET_STREAM = "application/octet-stream"
"""The same bytes under the generic media type, for clients (and client generators) that
take only that one for a binary answer; sent when ``Accept`` asks for it alone."""


def content(fmt: str) -> dict[str, Any]:
    """The OpenAPI ``content`` of the ``fmt`` route's 200 answer: the image's media type and,
    as the same bytes, ``application/octet-stream`` (answered when Accept names only it)."""
    media_type = FORMATS[fmt]
    return {
        media_type: CONTENT[media_type],
        OCTET_STREAM: {"schema": {"type": "string", "format": "binary"}},
    }


def wants_octet_stream(accept: str | None) -> bool:
    """True when an Accept header asks for application/octet-stream and no image type."""
    types = [t.split(";")[0].strip() for t in (accept or "").split(",")]
    return OCTET_STREAM in types and not any(t.startswith("image/") for t in types)


def with_format(body: Any, fmt: str) -> dict:
    """The body as JSON with ``format`` set to the route's ``fmt``; 422 when the body asked
    for another format."""
    if "format" in body.model_fields_set and body.format != fmt:
        raise field_error(
            "format",
            "matches_route",
            f"'{body.format}' on a route that answers {fmt}: leave format out or use the "
            f"{body.format} route",
        )
    return {**body.model_dump(mode="json"), "format": fmt}


def encoded(data: bytes, content_type: str) -> dict:
    """The worker job's answer for an image."""
    return {"content_type": content_type, "data_b64": base64.b64encode(data).decode("ascii")}


def response(result: dict, accept: str | None = None) -> Response:
    """The route's answer for a worker job's image: its bytes, never cached; under
    application/octet-stream when ``accept`` (the request's Accept) asks for that alone."""
    media_type = OCTET_STREAM if wants_octet_stream(accept) else result["content_type"]
    return Response(
        content=base64.b64decode(result["data_b64"]),
        media_type=media_type,
        headers={"cache-control": "no-store"},
    )
