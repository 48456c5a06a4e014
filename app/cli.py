"""The ``loopbend`` command line: estimates, simulations and the server."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from solver.case import Case


def _case_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("case (defaults: the paper's case)")
    g.add_argument("--force-N", type=float, help="protraction force P, N")
    g.add_argument("--friction", type=float, help="friction coefficient mu")
    g.add_argument("--bracket-width-mm", type=float, help="molar bracket width W, mm")
    g.add_argument("--loop-diameter-mm", type=float, help="loop diameter D, mm (0 = no loop)")
    g.add_argument("--loop-distance-mm", type=float, help="loop distance from molar bracket, mm")
    g.add_argument("--interbracket-mm", type=float, help="molar to premolar bracket distance, mm")
    g.add_argument("--steps", type=int, help="remodelling steps N")
    g.add_argument("--case-json", help="a full case as JSON (flags above override it)")
    g.add_argument("--json", action="store_true", help="print JSON instead of a table")


def case_from_args(args: argparse.Namespace) -> Case:
    """Build a validated Case from the flags."""
    data: dict = json.loads(args.case_json) if args.case_json else {}

    def put(section: str, key: str, value: object) -> None:
        if value is not None:
            data.setdefault(section, {})[key] = value

    put("mechanics", "protraction_force_N", args.force_N)
    put("mechanics", "friction_coefficient", args.friction)
    put("brackets", "molar_bracket_width_mm", args.bracket_width_mm)
    put("loop", "diameter_mm", args.loop_diameter_mm)
    put("loop", "distance_from_molar_bracket_mm", args.loop_distance_mm)
    put("brackets", "interbracket_distance_mm", args.interbracket_mm)
    if args.steps is not None:
        data["steps"] = args.steps
    return Case.model_validate(data)


def _print(payload: dict, as_json: bool, title: str) -> None:
    if as_json:
        print(json.dumps(payload, indent=2))
        return
    print(title)
    for key, value in _flatten(payload):
        print(f"  {key:<34} {value:.4g}" if isinstance(value, float) else f"  {key:<34} {value}")


def _flatten(payload: dict, prefix: str = "") -> list[tuple[str, object]]:
    rows: list[tuple[str, object]] = []
    for key, value in payload.items():
        if isinstance(value, dict):
            rows.extend(_flatten(value, f"{prefix}{key}."))
        elif not isinstance(value, list):
            rows.append((f"{prefix}{key}", value))
    return rows


def cmd_beam(args: argparse.Namespace) -> int:
    from app.routers.beam import beam_response
    from app.schemas import BeamRequest

    request = BeamRequest(case=case_from_args(args), net_force_N=args.net_force_N)
    _print(beam_response(request).model_dump(), args.json, "Beam-theory estimate (deg, N)")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from app.settings import get_settings

    settings = get_settings()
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

    text = json.dumps(app.openapi(), indent=2, sort_keys=True) + "\n"
    if args.output == "-":
        sys.stdout.write(text)
    else:
        with open(args.output, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0




def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="loopbend", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("beam", help="beam-theory estimate (paper equations 2 to 5)")
    _case_arguments(p)
    p.add_argument("--net-force-N", type=float, help="fix the net force F instead of P and mu")
    p.set_defaults(func=cmd_beam)

    p = sub.add_parser("serve", help="run the HTTP service")
    p.add_argument("--host", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="port (default 8000)")
    p.add_argument("--workers", type=int, help="HTTP worker processes")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("openapi", help="write the OpenAPI document (default: openapi.json)")
    p.add_argument("-o", "--output", default="openapi.json", help="file, or - for stdout")
    p.set_defaults(func=cmd_openapi)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from pydantic import ValidationError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValidationError as exc:
        for err in exc.errors():
            path = ".".join(str(p) for p in err["loc"]) or "case"
            print(f"error: {path}: {err['msg']}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
