"""What the commands share: the case flags, the bend flags, printing and progress lines."""

from __future__ import annotations

import argparse
import json
import sys

from solver.api import Case


def case_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("case (defaults: the paper's case)")
    g.add_argument("--force-N", type=float, help="protraction force P, N")
    g.add_argument("--friction", type=float, help="friction coefficient mu")
    g.add_argument("--bracket-width-mm", type=float, help="molar bracket width W, mm")
    g.add_argument("--loop-diameter-mm", type=float, help="loop diameter D, mm (0 = no loop)")
    g.add_argument("--loop-distance-mm", type=float, help="loop distance from molar bracket, mm")
    g.add_argument("--interbracket-mm", type=float, help="molar to premolar bracket distance, mm")
    g.add_argument("--wire-height-in", type=float, help="wire height along z, in (e.g. 0.018)")
    g.add_argument("--wire-width-in", type=float, help="wire width along y, in (e.g. 0.025)")
    g.add_argument("--steps", type=int, help="remodelling steps N")
    g.add_argument("--case-json", help="a full case as JSON (flags above override it)")
    g.add_argument("--json", action="store_true", help="print JSON instead of a table")


class UsageError(Exception):
    """A command-line input the commands cannot use: printed as one line, exit status 2."""


def _case_json(text: str | None) -> dict:
    if not text:
        return {}
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(
            f"--case-json is not valid JSON: {exc.msg} at character {exc.pos}"
        ) from None
    if not isinstance(data, dict):
        raise UsageError(f"--case-json must be a JSON object (a case), not {type(data).__name__}")
    return data


def case_from_args(args: argparse.Namespace) -> Case:
    """Build a validated Case from the flags."""
    data = _case_json(args.case_json)

    def put(section: str, key: str, value: object) -> None:
        if value is None:
            return
        part = data.setdefault(section, {})
        if not isinstance(part, dict):
            raise UsageError(f"--case-json: {section} must be a JSON object")
        part[key] = value

    put("mechanics", "protraction_force_N", args.force_N)
    put("mechanics", "friction_coefficient", args.friction)
    put("brackets", "molar_bracket_width_mm", args.bracket_width_mm)
    put("loop", "diameter_mm", args.loop_diameter_mm)
    put("loop", "distance_from_molar_bracket_mm", args.loop_distance_mm)
    put("brackets", "interbracket_distance_mm", args.interbracket_mm)
    put("wire", "height_in", args.wire_height_in)
    put("wire", "width_in", args.wire_width_in)
    if args.steps is not None:
        data["steps"] = args.steps
    case = Case.model_validate(data)
    from app import limits
    from app.settings import get_settings

    limits.check_steps(case, get_settings())  # the service's one step limit
    return case


def print_payload(payload: dict, as_json: bool, title: str) -> None:
    if as_json:
        print(json.dumps(payload, indent=2))
        return
    print(title)
    for key, value in _flatten(payload):
        print(f"  {key:<34} {value:.4g}" if isinstance(value, float) else f"  {key:<34} {value}")
    for line in caveat_lines(payload.get("caveats", [])):
        print(line)


def caveat_lines(caveats: list[dict]) -> list[str]:
    """The answer's caveats under its table: one line each, code, field and sentence."""
    if not caveats:
        return ["caveats: none"]
    lines = ["caveats:"]
    for c in caveats:
        where = f" ({c['field']})" if c.get("field") else ""
        lines.append(f"  - {c['code']}{where}: {c['message']}")
    return lines


def _flatten(payload: dict, prefix: str = "") -> list[tuple[str, object]]:
    rows: list[tuple[str, object]] = []
    for key, value in payload.items():
        if isinstance(value, dict):
            rows.extend(_flatten(value, f"{prefix}{key}."))
        elif not isinstance(value, list):
            rows.append((f"{prefix}{key}", value))
    return rows


def bend_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--bends", nargs=2, type=float, metavar=("TB", "TI"), help="tip-back and toe-in bends, deg"
    )
    parser.add_argument(
        "--moments",
        nargs=2,
        type=float,
        metavar=("M1", "M2"),
        help="bends as the paper's moment pairs m1 m2, N mm",
    )


def bends_payload(args: argparse.Namespace) -> dict:
    if args.moments is not None:
        return {"m1_Nmm": args.moments[0], "m2_Nmm": args.moments[1]}
    if args.bends is not None:
        return {"tip_back_deg": args.bends[0], "toe_in_deg": args.bends[1]}
    return {}


def progress_counter(what: str):
    """A one-line progress counter on stderr, ``what k/n``."""

    def report(done: int, total: int) -> None:
        end = "\n" if done == total else ""
        print(f"\r{what}: {done}/{total}", end=end, file=sys.stderr, flush=True)

    return report


class StatusLine:
    """One status line on stderr, rewritten in place on a terminal (``\\r``)."""

    def __init__(self, what: str) -> None:
        import time

        self._what, self._start, self._time = what, time.perf_counter(), time.perf_counter
        self._tty = sys.stderr.isatty()
        self._last = 0.0

    def update(self, text: str) -> None:
        now = self._time()
        if not self._tty and now - self._last < 0.5:
            return
        self._last = now
        line = f"{self._what}: {text} ({now - self._start:.1f} s)"
        sys.stderr.write(("\r" + line.ljust(78)) if self._tty else line + "\n")
        sys.stderr.flush()

    def done(self, text: str) -> None:
        self._last = -1.0
        self.update(text)
        if self._tty:
            sys.stderr.write("\n")
