"""The ``loopbend`` command line: estimates, simulations and the server."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from app.cli import anatomy, calibrate, forward, server, storage, sweep, validate
from app.cli.common import UsageError


def build_parser() -> argparse.ArgumentParser:
    """Every command, in the order ``loopbend --help`` lists them."""
    parser = argparse.ArgumentParser(prog="loopbend", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    forward.add_beam_command(sub)
    forward.add_simulate_command(sub)
    forward.add_optimise_command(sub)
    validate.add_validate_command(sub)
    calibrate.add_calibrate_command(sub)
    server.add_serve_command(sub)
    forward.add_plot_command(sub)
    server.add_openapi_command(sub)
    storage.add_storage_commands(sub)
    sweep.add_sweep_command(sub)
    anatomy.add_anatomy_command(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from pydantic import ValidationError

    from app.errors import ServiceError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValidationError as exc:
        for err in exc.errors():
            path = ".".join(str(p) for p in err["loc"]) or "case"
            print(f"error: {path}: {err['msg']}", file=sys.stderr)
        return 2
    except ServiceError as exc:  # a limit of the service, e.g. LOOPBEND_MAX_STEPS
        print(f"error: {exc.message}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
