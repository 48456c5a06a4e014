"""``loopbend calibrate``: a fit of model parameters to observations in a JSON file."""

from __future__ import annotations

import argparse
import json
import sys

from app.cli.common import StatusLine, caveat_lines


def _calibration_table(result: dict) -> str:
    lines = [
        "Calibration (catalogue units; 95 % intervals on the log scale)",
        "| parameter | value | standard error | 95 % interval | start |",
        "|---|---|---|---|---|",
    ]
    for p in result["parameters"]:
        se = "-" if p["standard_error"] is None else f"{p['standard_error']:.3g}"
        iv = p["interval_95"]
        iv_text = "-" if iv is None else f"{iv['low']:.4g} to {iv['high']:.4g}"
        flag = " (at a bound)" if p["at_bound"] else ""
        lines.append(
            f"| {p['name']} | {p['value']:.4g}{flag} | {se} | {iv_text} | {p['start']:.4g} |"
        )
    lines += [
        "",
        "| observation | quantity | step | observed | model | (model - obs) / sigma |",
        "|---|---|---|---|---|---|",
    ]
    for x in result["residuals"]:
        label = x["label"] or str(x["observation"])
        lines.append(
            f"| {label} | {x['quantity']} | {x['step']} | {x['observed']:+.3f} | "
            f"{x['model']:+.3f} | {x['weighted_residual']:+.2f} |"
        )
    ident = result["identifiability"]
    lines.append("")
    lines.append("identifiable: yes" if ident["identifiable"] else "identifiable: NO")
    lines += [f"  - {m}" for m in ident["messages"]]
    s = result["solver"]
    lines.append(
        f"solver: {s['status']} in {s['iterations']} iterations, "
        f"{s['wall_ms']:.0f} ms. {s['message']}"
    )
    lines += caveat_lines(result["caveats"])
    return "\n".join(lines)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from app.errors import ServiceError
    from app.schemas.calibrate import CalibrateRequest
    from app.services.calibrate import calibrate

    with open(args.observations, encoding="utf-8") as fh:
        body = json.load(fh)
    request = CalibrateRequest.model_validate(body)
    progress = StatusLine("fitting")
    try:
        result = calibrate(
            request,
            progress=lambda k, ssr: progress.update(
                f"evaluation {k}, weighted sum of squares {ssr:.4g}"
            ),
        )
    except ServiceError as exc:
        for d in exc.details or [{"field": "body", "message": exc.message}]:
            print(f"error: {d['field']}: {d['message']}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    progress.done(result["solver"]["status"])
    if args.case_out:
        with open(args.case_out, "w", encoding="utf-8") as fh:
            json.dump(result["case"], fh, indent=2)
            fh.write("\n")
    print(json.dumps(result, indent=2) if args.json else _calibration_table(result))
    return 0 if result["solver"]["success"] else 1


def add_calibrate_command(sub: argparse._SubParsersAction) -> None:
    """``loopbend calibrate``: fit parameters to observations."""
    p = sub.add_parser("calibrate", help="fit model parameters to observations (JSON file)")
    p.add_argument("observations", help="a /v1/calibrate request body as a JSON file")
    p.add_argument("--json", action="store_true", help="print the JSON answer")
    p.add_argument("--case-out", help="write the calibrated case to this JSON file")
    p.set_defaults(func=cmd_calibrate)
