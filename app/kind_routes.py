"""Route factories for the kinds of ``app.registry``: a POST that hands its body to the
solver pool and answers the job's JSON, and a kind's figure routes (one per image format,
plus the hidden route that takes ``format`` in the body). The routers of ``app.routers``
call them (here, not there: a router imports no other router).

An endpoint's name is ``post_`` and its path (``/simulate/plot`` -> ``post_simulate_plot``):
FastAPI makes the operation id of it.

(No ``from __future__ import annotations`` here: an endpoint's body annotation is the kind's
``app.deps.limited_body`` type, built when the route is, and FastAPI reads annotations from
the function itself; as strings they would be looked up in this module and not be found.)
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response
from pydantic import BaseModel

from app import metrics, registry
from app.deps import PoolDep, limited_body
from app.errors import SOLVER_RESPONSES
from app.services import figures


def endpoint_name(path: str) -> str:
    """``post_`` and the path's segments joined by ``_`` (``/map/plot`` -> ``post_map_plot``)."""
    return "post_" + path.strip("/").replace("/", "_")


def post_kind(
    router: APIRouter,
    kind: str,
    path: str,
    *,
    summary: str,
    description: str,
    responses: dict[int | str, dict[str, Any]] = SOLVER_RESPONSES,
    check: Callable[[BaseModel], None] | None = None,
    observe_solver: bool = False,
    answer: Callable[[BaseModel], Any] | None = None,
) -> None:
    """``POST path`` on ``router``: the body of ``kind`` (within its limits), answered with
    the kind's response model.

    The answer is the worker's job run on the pool, after ``check(body)`` if given; with
    ``observe_solver`` the answer's ``solver`` status and iterations go to the metrics.
    ``answer`` instead answers in the route itself, synchronously (FastAPI runs it in its
    thread pool), for a kind cheap enough to need no worker.
    """
    body_type = limited_body(kind)

    if answer is not None:

        def endpoint(body: body_type) -> Any:
            return answer(body)

    else:

        async def endpoint(body: body_type, pool: PoolDep) -> Any:
            if check is not None:
                check(body)
            result = await pool.run(kind, body.model_dump(mode="json"))
            if observe_solver:
                metrics.observe_solver(result["solver"]["status"], result["solver"]["iterations"])
            return result

    endpoint.__name__ = endpoint_name(path)
    router.post(
        path,
        response_model=registry.BY_NAME[kind].response_model(),
        responses=responses,
        summary=summary,
        description=description,
    )(endpoint)


@dataclass(frozen=True)
class FigureRoutes:
    """What a kind's figure routes say: ``figure`` names the image ("The map figure"),
    ``sizes`` adds a format's size to its 200 answer's description, ``summary`` and
    ``description`` are shared by the per-format routes (each adds its format); the hidden
    route's are ``any_format_answer`` (its 200 answer) and ``any_format_description``."""

    kind: str
    path: str
    figure: str
    summary: str
    description: str
    any_format_answer: str
    any_format_description: str
    sizes: dict[str, str] | None = None


def post_figures(router: APIRouter, spec: FigureRoutes) -> None:
    """``POST {path}/png``, ``POST {path}/svg`` (each answers its format only; ``format``
    in the body may be left out, a different one is 422), then ``POST {path}`` with the
    format in the body, left out of the docs."""
    body_type = limited_body(spec.kind)
    for fmt, media_type in figures.FORMATS.items():
        size = f" ({spec.sizes[fmt]})" if spec.sizes else ""
        router.post(
            f"{spec.path}/{fmt}",
            response_class=Response,
            responses={
                200: {
                    "description": f"{spec.figure} as {media_type}{size}; the same bytes as "
                    "application/octet-stream when Accept asks for that alone.",
                    "content": figures.content(fmt),
                },
                **SOLVER_RESPONSES,
            },
            summary=f"{spec.summary} ({fmt.upper()})",
            description=spec.description + f" Answers {media_type} only; `format` in the "
            "body may be left out (a different one is 422).",
        )(_image_endpoint(spec, fmt, body_type))

    async def any_format(body: body_type, pool: PoolDep) -> Response:
        return figures.response(await pool.run(spec.kind, body.model_dump(mode="json")))

    any_format.__name__ = endpoint_name(spec.path)
    router.post(
        spec.path,
        include_in_schema=False,
        response_class=Response,
        responses={
            200: {"description": spec.any_format_answer, "content": figures.CONTENT},
            **SOLVER_RESPONSES,
        },
        summary=f"{spec.summary} (PNG or SVG)",
        description=spec.any_format_description,
    )(any_format)


def _image_endpoint(spec: FigureRoutes, fmt: str, body_type: Any) -> Callable[..., Any]:
    """The endpoint of ``POST {path}/{fmt}``: the figure in ``fmt``, as Accept asks."""

    async def image(request: Request, body: body_type, pool: PoolDep) -> Response:
        result = await pool.run(spec.kind, figures.with_format(body, fmt))
        return figures.response(result, request.headers.get("accept"))

    image.__name__ = endpoint_name(f"{spec.path}/{fmt}")
    return image
