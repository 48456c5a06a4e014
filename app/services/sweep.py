"""Parameter sweeps: the service's bounded sweep request and the command line's table files.

``sweep_job`` runs a SweepSpec on this machine (batches one after the other, a vectorised
evaluation each) and answers the table as columns; ``write_table`` writes a table as Parquet
(``pyarrow``, from the ``sweep`` extra) or CSV, with the spec in the Parquet metadata.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from pathlib import Path

from app.services import caveats

Progress = Callable[[int, int], None]


def sweep_job(payload: dict, progress: Progress | None = None) -> dict:
    """Worker job: a SweepSpec as JSON in, ``{"columns", "rows", ...}`` out."""
    from solver.api import SweepSpec, run_sweep

    spec = SweepSpec.model_validate(payload)
    if progress is None:  # a background job: the rows done become the job's progress
        progress = _report_fraction
    table = run_sweep(spec, progress=progress)
    names = list(table)
    n = len(table["row"]) if table else 0
    errors = sum(e is not None for e in table.get("error", []))
    notes = [
        "every row is a forward run from the unloaded start; its state is that after "
        "the last completed step (steps_completed, closed_space)",
        "bends given as moment pairs are converted with each row's case "
        "(beta = m h / (E I)); tip_back_deg and toe_in_deg are the angles used",
        f"{errors} of {n} rows were rejected by the model; their error says why and "
        "their state is null",
    ]
    return {
        "columns": names,
        "rows": [[table[c][i] for c in names] for i in range(n)],
        "row_count": n,
        "error_count": errors,
        "assumptions": notes,
        "caveats": caveats.assumptions(notes[:2])
        + caveats.assumptions(notes[2:], code="points_rejected" if errors else "model_assumption"),
    }


def _clean(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_table(table: dict[str, list], path: str | Path, spec: dict | None = None) -> Path:
    """Write ``table`` (columns) to ``path``: ``.parquet`` (needs pyarrow) or ``.csv``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        names = list(table)
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(names)
            for i in range(len(table[names[0]]) if names else 0):
                writer.writerow(["" if (v := _clean(table[c][i])) is None else v for c in names])
        return path
    if suffix not in (".parquet", ".pq"):
        raise ValueError(f"--out must end in .parquet or .csv, not {path.name!r}")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise RuntimeError(
            "writing Parquet needs pyarrow: pip install 'loopbend[sweep]' (or write .csv)"
        ) from exc
    columns = {name: pa.array([_clean(v) for v in values]) for name, values in table.items()}
    arrow = pa.table(columns)
    if spec is not None:
        arrow = arrow.replace_schema_metadata({"loopbend.sweep_spec": json.dumps(spec)})
    pq.write_table(arrow, path)
    return path


def _report_fraction(done: int, total: int) -> None:
    from app import progress

    progress.report(done / total if total else 1.0)
