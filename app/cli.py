"""The ``loopbend`` command line: estimates, simulations and the server."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from solver.model.case import Case


def _case_arguments(parser: argparse.ArgumentParser) -> None:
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
    from app.schemas import BeamRequest
    from app.services.beam import beam_response

    request = BeamRequest(case=case_from_args(args), net_force_N=args.net_force_N)
    _print(beam_response(request).model_dump(), args.json, "Beam-theory estimate (deg, N)")
    return 0


def _bend_arguments(parser: argparse.ArgumentParser) -> None:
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


def _bends_payload(args: argparse.Namespace) -> dict:
    if args.moments is not None:
        return {"m1_Nmm": args.moments[0], "m2_Nmm": args.moments[1]}
    if args.bends is not None:
        return {"tip_back_deg": args.bends[0], "toe_in_deg": args.bends[1]}
    return {}


def cmd_simulate(args: argparse.Namespace) -> int:
    from app.schemas import SimulateRequest
    from app.services.simulate import simulate_job

    request = SimulateRequest.model_validate(
        {
            "case": case_from_args(args).model_dump(mode="json"),
            "bends": _bends_payload(args),
            "history_every": args.history_every,
        }
    )
    result = simulate_job(request.model_dump(mode="json"))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    _print(
        {
            "bends": result["bends"],
            "final": result["final"],
            "steps_completed": result["steps_completed"],
            "closed_space": result["closed_space"],
            "timing_ms": result["timing_ms"],
        },
        False,
        "Forward simulation: the molar after the last step (deg, mm, N)",
    )
    return 0


def cmd_optimise(args: argparse.Namespace) -> int:
    from app.schemas import OptimiseRequest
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
    _print(result, args.json, "Optimal bends, verified by a forward run (deg, N mm, mm)")
    return 0 if result["solver"]["success"] else 1


def cmd_validate(args: argparse.Namespace) -> int:
    if getattr(args, "holdout", False):
        return cmd_validate_holdout(args)
    from solver.validation.paper import moment_driven_table, validate_against_paper

    if args.json and args.moments:
        columns = moment_driven_table(progress=_progress("moment-driven columns"))
        print(json.dumps([c.as_dict() for c in columns], indent=2))
        return 0
    rows = [row.as_dict() for row in validate_against_paper()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("The paper's FE cases with the bend angles it prints:\n")
    print(_paper_table(rows))
    columns = moment_driven_table(progress=_progress("moment-driven columns"))
    print(
        "\nThe FE's own controls, the moment pairs m1 / m2 (N mm, h = "
        "case.mechanics.bend_element_length_mm), one column per mechanism of MODEL.md 5.2:\n"
    )
    print(_moment_table(columns))
    return 0


def _progress(what: str):
    """A one-line progress counter on stderr, ``what k/n``."""

    def report(done: int, total: int) -> None:
        end = "\n" if done == total else ""
        print(f"\r{what}: {done}/{total}", end=end, file=sys.stderr, flush=True)

    return report


def _moment_table(columns: list) -> str:
    """Markdown: FE case x quantity rows, FE then one column per model variant."""
    from solver.validation.paper import FE_BODILY_LIMIT_DEG, FE_LEG_ANGLES_DEG, FE_OPTIMUM_NMM

    def cell(value: object, fmt: str) -> str:
        return "-" if value is None else fmt.format(value)

    names = [c.name for c in columns]
    lines = [
        "| FE case (m1 / m2, N mm) | quantity | FE | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    quantities = (
        ("tip (deg)", "tip_deg", "fe_tip_deg", "{:+.2f}"),
        ("rotation (deg)", "rotation_deg", "fe_rotation_deg", "{:+.2f}"),
        ("mesial (mm)", "mesial_mm", "fe_mesial_mm", "{:.2f}"),
        ("net force (N)", "net_force_N", "fe_net_force_N", "{:.2f}"),
        ("anchorage mesial (mm)", "anchorage_mesial_mm", None, "{:+.2f}"),
        ("anchorage tip (deg)", "anchorage_tip_deg", None, "{:+.2f}"),
    )
    for i, first in enumerate(columns[0].rows):
        for label, key, fe_key, fmt in quantities:
            fe = cell(getattr(first, fe_key), fmt) if fe_key else "-"
            if first.fe_tip_deg is None and key in ("tip_deg", "rotation_deg"):
                fe = f"under {FE_BODILY_LIMIT_DEG:g}"
            model = [cell(getattr(c.rows[i], key), fmt) for c in columns]
            lines.append(f"| {first.label} | {label} | {fe} | " + " | ".join(model) + " |")
    for k, name in enumerate(("m1", "m2")):
        model = [cell(c.optimal_m1_Nmm if k == 0 else c.optimal_m2_Nmm, "{:.0f}") for c in columns]
        lines.append(
            f"| optimum (bodily) | {name} (N mm) | {FE_OPTIMUM_NMM[k]:.0f} | "
            + " | ".join(model)
            + " |"
        )
    for j, (pair, fe) in enumerate(FE_LEG_ANGLES_DEG.items()):
        model = [
            f"{c.leg_angles[j]['tip_back_deg']:.1f} / {c.leg_angles[j]['toe_in_deg']:.2f}"
            for c in columns
        ]
        lines.append(
            f"| {pair[0]:.0f} / {pair[1]:.0f} | leg angles TB / TI (deg) | {fe[0]} / {fe[1]} | "
            + " | ".join(model)
            + " |"
        )
    return "\n".join(lines)


def _paper_table(rows: list[dict]) -> str:
    def cell(value: object, fmt: str = "{:+.2f}") -> str:
        return "-" if value is None else fmt.format(value)

    lines = ["| bends TB / TI (deg) | quantity | paper (FE) | model |", "|---|---|---|---|"]
    for row in rows:
        label = row["label"]
        for key, unit in (
            ("tip", "deg"),
            ("rotation", "deg"),
            ("mesial", "mm"),
            ("net_force", "N"),
        ):
            paper, model = row.get(f"paper_{key}_{unit}"), row.get(f"model_{key}_{unit}")
            if paper is None and model is None:
                continue
            lines.append(f"| {label} | {key} ({unit}) | {cell(paper)} | {cell(model)} |")
    return "\n".join(lines)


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


# ---- database and API keys


def _storage():
    from app.settings import get_settings
    from app.storage import Storage

    storage = Storage.from_settings(get_settings())
    storage.upgrade()
    return storage


def cmd_db(args: argparse.Namespace) -> int:
    from app.db import migrate
    from app.settings import get_settings
    from app.storage import Storage

    if args.action in ("check", "backup"):
        from app.db import admin

        return admin.command(args.action, args.path, get_settings())
    storage = Storage.from_settings(get_settings())
    if args.action == "upgrade":
        revision = storage.upgrade()
        print(f"database {storage.description} is at revision {revision} (newest)")
    else:
        current = migrate.current_revision(storage.engine)
        head = migrate.head_revision()
        state = "newest" if current == head else f"newest is {head}: run loopbend db upgrade"
        print(f"database {storage.description} is at revision {current} ({state})")
    storage.close()
    return 0


def cmd_keys(args: argparse.Namespace) -> int:
    import secrets

    from sqlalchemy.exc import IntegrityError

    from app.db import keys as db_keys
    from app.security import key_sha256
    from app.settings import CLIENT_NAME

    if args.action in ("add", "remove") and not args.name:
        print(
            f"error: loopbend keys {args.action} NAME: the client's name is missing",
            file=sys.stderr,
        )
        return 2
    storage = _storage()
    try:
        if args.action == "add":
            if not CLIENT_NAME.fullmatch(args.name):
                print("error: NAME must be 1 to 64 of A-Z a-z 0-9 . _ -", file=sys.stderr)
                return 2
            key = secrets.token_urlsafe(32)
            try:
                storage.run(db_keys.add, args.name, key_sha256(key))
            except IntegrityError:
                print(
                    f"error: client {args.name!r} already has a key; "
                    f"`loopbend keys remove {args.name}` first",
                    file=sys.stderr,
                )
                return 2
            print(key)
            print(
                f"(shown once) the key of client {args.name!r}; only its SHA-256 is stored, "
                f"in the api_keys table of {storage.description}. A running server "
                "accepts it within 5 s.",
                file=sys.stderr,
            )
        elif args.action == "remove":
            if not storage.run(db_keys.remove, args.name):
                print(f"error: no stored key for client {args.name!r}", file=sys.stderr)
                return 2
            print(f"removed the key of client {args.name!r} from {storage.description}")
        else:
            for name, created in storage.run(db_keys.listing):
                print(f"{name}\t{created.isoformat(timespec='seconds')}")
    finally:
        storage.close()
    return 0


def add_storage_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("db", help="database migrations (run at start too), check, backup")
    p.add_argument(
        "action",
        choices=["upgrade", "current", "check", "backup"],
        help="upgrade: migrate to the newest revision; current: show the revision; check: "
        "revision, integrity and a write (of PATH, an SQLite file, if given); backup PATH: "
        "SQLite online backup to a new file",
    )
    p.add_argument("path", nargs="?", help="check: an SQLite file; backup: the new file")
    p.set_defaults(func=cmd_db)

    p = sub.add_parser("keys", help="per-client API keys stored as SHA-256 in the database")
    p.add_argument("action", choices=["add", "list", "remove"])
    p.add_argument("name", nargs="?", help="client name (add, remove)")
    p.set_defaults(func=cmd_keys)


# --- loopbend sweep ---
def _sweep_progress(total: int, enabled: bool):
    """(report(done, total), close()): a tqdm bar on stderr (the ``sweep`` extra), else the
    one-line counter; nothing with ``--no-progress``."""
    if not enabled:
        return (lambda done, total: None), (lambda: None)
    try:
        from tqdm import tqdm
    except ImportError:
        return _progress("sweep cases"), (lambda: None)
    bar = tqdm(total=total, unit="case", desc="sweep", file=sys.stderr)
    return (lambda done, total: bar.update(done - bar.n)), bar.close


def cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pydantic import ValidationError

    from app.services.sweep import write_table
    from solver.studies import sweep

    try:
        spec = sweep.SweepSpec.model_validate(json.loads(Path(args.spec).read_text()))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: cannot read {args.spec}: {exc}", file=sys.stderr)
        return 2
    except ValidationError as exc:
        for err in exc.errors():
            path = ".".join(str(p) for p in err["loc"]) or "spec"
            print(f"error: {args.spec}: {path}: {err['msg']} ({err['type']})", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.suffix.lower() not in (".parquet", ".pq", ".csv"):
        print(f"error: --out must end in .parquet or .csv, not {out.name!r}", file=sys.stderr)
        return 2
    total = spec.row_count()
    report, close = _sweep_progress(total, not args.no_progress)
    try:
        if args.dask:
            from solver.studies import sweep_dask

            table = sweep_dask.run(
                spec,
                args.dask,
                batch_size=args.batch_size,
                workers=args.workers,
                progress=report,
            )
        else:
            table = sweep.run(spec, batch_size=args.batch_size, progress=report)
    finally:
        close()
    write_table(table, out, spec.model_dump(mode="json", exclude_none=True))
    rejected = sum(e is not None for e in table.get("error", []))
    where = f"Dask ({args.dask})" if args.dask else "this machine"
    print(
        f"{total} cases on {where}, {rejected} rejected by the model (see the error column) "
        f"-> {out}"
    )
    return 0


def add_sweep_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep (JSON spec) to a Parquet or CSV table",
        description="Base case plus lists or ranges of any case fields and bends, Cartesian or "
        "random (seeded); each row the inputs and the final state. Vectorised batches on this "
        "machine, or on Dask with --dask.",
    )
    p.add_argument("spec", help="the sweep as JSON (see docs/OPERATIONS.md, Sweeps)")
    p.add_argument("--out", required=True, help="results.parquet or results.csv")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run the batches on Dask: 'local' (a LocalCluster here) or tcp://host:8786",
    )
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--batch-size", type=int, default=500, help="rows per batch (default 500)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


# ----------------------------------------------------------------------------- calibration


class _Progress:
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
    lines += [f"assumed: {a}" for a in result["assumptions"]]
    return "\n".join(lines)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from app.errors import ServiceError
    from app.schemas import CalibrateRequest
    from app.services.calibrate import calibrate

    with open(args.observations, encoding="utf-8") as fh:
        body = json.load(fh)
    request = CalibrateRequest.model_validate(body)
    progress = _Progress("fitting")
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


def cmd_validate_holdout(args: argparse.Namespace) -> int:
    from solver.validation import holdout

    progress = _Progress("hold-out")
    folds = holdout.holdout(progress=lambda k, n: progress.update(f"fold {k} of {n} fitted"))
    progress.done("done")
    if args.json:
        from dataclasses import asdict

        print(json.dumps([asdict(f) for f in folds], indent=2))
    else:
        print(holdout.table(folds))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="loopbend", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("beam", help="beam-theory estimate (paper equations 2 to 5)")
    _case_arguments(p)
    p.add_argument("--net-force-N", type=float, help="fix the net force F instead of P and mu")
    p.set_defaults(func=cmd_beam)

    p = sub.add_parser("simulate", help="forward simulation over the remodelling steps")
    _case_arguments(p)
    _bend_arguments(p)
    p.add_argument("--history-every", type=int, default=100, help="history sampling, steps")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("optimise", help="optimal tip-back and toe-in bends (IPOPT)")
    _case_arguments(p)
    p.add_argument("--objective", choices=["final", "trajectory"], default="final")
    p.add_argument("--max-tip-back-deg", type=float, help="upper bound on tip-back, deg")
    p.add_argument("--max-toe-in-deg", type=float, help="upper bound on toe-in, deg")
    p.set_defaults(func=cmd_optimise)

    p = sub.add_parser(
        "validate",
        help="the paper's three FE cases, paper against model: with its bend angles, and "
        "driven by its moment pairs for each mechanism of MODEL.md 5.2",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--moments",
        action="store_true",
        help="with --json: the moment-driven columns instead of the angle table",
    )
    p.add_argument(
        "--holdout",
        action="store_true",
        help="fit on two FE cases (driven by the FE's moments), predict the third",
    )
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("calibrate", help="fit model parameters to observations (JSON file)")
    p.add_argument("observations", help="a /v1/calibrate request body as a JSON file")
    p.add_argument("--json", action="store_true", help="print the JSON answer")
    p.add_argument("--case-out", help="write the calibrated case to this JSON file")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("serve", help="run the HTTP service")
    p.add_argument("--host", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="port (default 8000)")
    p.add_argument("--workers", type=int, help="HTTP worker processes")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("plot", help="plot tip, rotation and movement against step to a file")
    _case_arguments(p)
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

    p = sub.add_parser("openapi", help="write the OpenAPI document (default: openapi.json)")
    p.add_argument("-o", "--output", default="openapi.json", help="file, or - for stdout")
    p.set_defaults(func=cmd_openapi)

    add_storage_commands(sub)
    add_sweep_command(sub)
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


if __name__ == "__main__":
    raise SystemExit(main())
