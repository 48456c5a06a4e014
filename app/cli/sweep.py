"""``loopbend sweep``: a parameter sweep to a Parquet or CSV table, here or on Dask."""

from __future__ import annotations

import argparse
import json
import sys

from app.cli.common import progress_counter


def _sweep_progress(total: int, enabled: bool):
    """(report(done, total), close()): a tqdm bar on stderr (the ``sweep`` extra), else the
    one-line counter; nothing with ``--no-progress``."""
    if not enabled:
        return (lambda done, total: None), (lambda: None)
    try:
        from tqdm import tqdm
    except ImportError:
        return progress_counter("sweep cases"), (lambda: None)
    bar = tqdm(total=total, unit="case", desc="sweep", file=sys.stderr)
    return (lambda done, total: bar.update(done - bar.n)), bar.close


def cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pydantic import ValidationError

    from app.services.sweep import write_table
    from solver.api import SweepSpec, run_sweep

    try:
        spec = SweepSpec.model_validate(json.loads(Path(args.spec).read_text()))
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
            from solver.api import run_sweep_on_dask

            table = run_sweep_on_dask(
                spec,
                args.dask,
                batch_size=args.batch_size,
                workers=args.workers,
                progress=report,
            )
        else:
            table = run_sweep(spec, batch_size=args.batch_size, progress=report)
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
