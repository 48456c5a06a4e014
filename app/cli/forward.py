"""``loopbend beam``, ``simulate``, ``optimise`` and ``plot``: one case, one answer."""

from __future__ import annotations

import argparse
import json
import os
import sys

from app.cli.common import (
    UsageError,
    bend_arguments,
    bends_payload,
    case_arguments,
    case_from_args,
    print_payload,
)


def cmd_beam(args: argparse.Namespace) -> int:
    from app.schemas.beam import BeamRequest
    from app.services.beam import beam_response

    request = BeamRequest(case=case_from_args(args), net_force_N=args.net_force_N)
    answer = beam_response(request).model_dump(mode="json")
    print_payload(answer, args.json, "Beam-theory estimate (deg, N)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from app.schemas.simulate import SimulateRequest
    from app.services.simulate import simulate_job

    request = SimulateRequest.model_validate(
        {
            "case": case_from_args(args).model_dump(mode="json"),
            "bends": bends_payload(args),
            "history_every": args.history_every,
        }
    )
    result = simulate_job(request.model_dump(mode="json"))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print_payload(
        {
            "bends": result["bends"],
            "final": result["final"],
            "steps_completed": result["steps_completed"],
            "closed_space": result["closed_space"],
            "timing_ms": result["timing_ms"],
            "caveats": result["caveats"],
        },
        False,
        "Forward simulation: the molar after the last step (deg, mm, N)",
    )
    return 0


def cmd_optimise(args: argparse.Namespace) -> int:
    from app.schemas.optimise import OptimiseRequest
    from app.services.optimise import optimise_job

    body: dict = {"case": case_from_args(args).model_dump(mode="json"), "objective": args.objective}
    bounds = {}
    if args.max_tip_back_deg is not None:
        bounds["tip_back_max_deg"] = args.max_tip_back_deg
    if args.max_toe_in_deg is not None:
        bounds["toe_in_max_deg"] = args.max_toe_in_deg
    if bounds:
        body["bounds"] = bounds
    result = optimise_job(OptimiseRequest.model_validate(body).model_dump(mode="json"))
    print_payload(result, args.json, "Optimal bends, verified by a forward run (deg, N mm, mm)")
    return 0 if result["solver"]["success"] else 1


PLOT_SUFFIXES = {".png": "png", ".svg": "svg"}


def _plot_format(out: str, asked: str | None) -> str:
    """The image format for ``out``: its suffix decides, and --format must agree with it."""
    suffix = os.path.splitext(out)[1].lower()
    fmt = PLOT_SUFFIXES.get(suffix)
    if fmt is None:
        raise UsageError(
            f"--out {out}: unknown suffix {suffix or '(none)'!r}; the plot is written as "
            ".png or .svg"
        )
    if asked is not None and asked != fmt:
        raise UsageError(f"--format {asked} does not match --out {out} (a {fmt} file name)")
    return fmt


def cmd_plot(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from app.services.plot import render_plot

    fmt = _plot_format(args.out, args.format)
    tip_back, toe_in = args.bends if args.bends else (0.0, 0.0)
    case = case_from_args(args)
    payload = {
        "case": case.model_dump(mode="json"),
        "bends": {"tip_back_deg": tip_back, "toe_in_deg": toe_in},
        "history_every": max(1, case.steps // 300),
        "format": fmt,
        "compare_without_bends": args.compare_without_bends,
    }
    try:
        data, _ = render_plot(payload)
    except ValidationError:
        raise
    except ValueError as exc:  # a run the model cannot make
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with open(args.out, "wb") as fh:
        fh.write(data)
    print(f"wrote {args.out} ({fmt}, {len(data)} bytes)")
    return 0


def add_beam_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend beam``: the paper's closed-form estimate."""
    p = sub.add_parser("beam", help="beam-theory estimate (paper equations 2 to 5)")
    case_arguments(p)
    p.add_argument("--net-force-N", type=float, help="fix the net force F instead of P and mu")
    p.set_defaults(func=cmd_beam)


def add_simulate_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend simulate``: the forward run."""
    p = sub.add_parser("simulate", help="forward simulation over the remodelling steps")
    case_arguments(p)
    bend_arguments(p)
    p.add_argument("--history-every", type=int, default=100, help="history sampling, steps")
    p.set_defaults(func=cmd_simulate)


def add_optimise_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend optimise``: the inverse solve."""
    p = sub.add_parser("optimise", help="optimal tip-back and toe-in bends (IPOPT)")
    case_arguments(p)
    p.add_argument("--objective", choices=["final", "trajectory"], default="final")
    p.add_argument("--max-tip-back-deg", type=float, help="upper bound on tip-back, deg")
    p.add_argument("--max-toe-in-deg", type=float, help="upper bound on toe-in, deg")
    p.set_defaults(func=cmd_optimise)


def add_plot_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend plot``: the forward run as a figure file."""
    p = sub.add_parser("plot", help="plot tip, rotation and movement against step to a file")
    case_arguments(p)
    p.add_argument(
        "--out", required=True, help="output file, .png or .svg (its suffix sets the format)"
    )
    p.add_argument(
        "--format",
        choices=["png", "svg"],
        help="image format; must agree with the suffix of --out",
    )
    p.add_argument(
        "--bends",
        nargs=2,
        type=float,
        metavar=("TIP_BACK_DEG", "TOE_IN_DEG"),
        help="tip-back and toe-in bends, deg (default 0 0)",
    )
    p.add_argument(
        "--compare-without-bends", action="store_true", help="overlay the run without bends"
    )
    p.set_defaults(func=cmd_plot)
