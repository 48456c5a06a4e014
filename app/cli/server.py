"""``loopbend serve`` and ``loopbend openapi``: the HTTP service and its API document."""

from __future__ import annotations

import argparse
import json
import sys


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from app.db import admin
    from app.settings import get_settings

    settings = get_settings()
    try:  # migrate and check once here, before several HTTP workers would race to
        admin.open_for_service(settings).close()
    except admin.StartRefused as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    uvicorn.run(
        "app.main:app",
        host=args.host or settings.host,
        port=args.port or settings.port,
        workers=args.workers or settings.workers,
        log_level=settings.log_level,
    )
    return 0


def cmd_openapi(args: argparse.Namespace) -> int:
    from app.main import app

    spec = app.openapi()
    text = json.dumps(spec, indent=2, sort_keys=True) + "\n"
    if args.output == "-":
        sys.stdout.write(text)
    else:
        with open(args.output, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(
            f"wrote {args.output} (OpenAPI {spec['openapi']}, {len(spec['paths'])} paths, "
            f"{len(text.encode())} bytes)"
        )
    return 0


def add_serve_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend serve``: run the HTTP service."""
    p = sub.add_parser("serve", help="run the HTTP service")
    p.add_argument("--host", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="port (default 8000)")
    p.add_argument("--workers", type=int, help="HTTP worker processes")
    p.set_defaults(func=cmd_serve)


def add_openapi_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend openapi``: write the OpenAPI document."""
    p = sub.add_parser("openapi", help="write the OpenAPI document (default: openapi.json)")
    p.add_argument("-o", "--output", default="openapi.json", help="file, or - for stdout")
    p.set_defaults(func=cmd_openapi)
