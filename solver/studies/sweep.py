"""Parameter sweeps: a base case, lists or ranges of any case fields and bends, final states.

A :class:`SweepSpec` (``solver.studies.sweep_spec``, CasADi-free) names a base case (partial,
``{}`` = the paper's), base bends, and the fields to vary by their dotted paths in the case
(``mechanics.friction_coefficient``, ``loop.diameter_mm``, ``steps``, ...) or
``bends.tip_back_deg`` / ``bends.toe_in_deg`` (or ``bends.m1_Nmm`` / ``bends.m2_Nmm``, the
paper's moment pairs). Each varied field takes a list of values or a range
``{start, stop, num}`` / ``{start, stop, step}``. ``sampling`` ``cartesian`` takes every
combination; ``random`` draws ``samples`` rows (a list: one of its values, a range: uniform on
[start, stop], integers for integer fields) from a NumPy generator seeded with ``seed``.

Rows are run in batches (:func:`run_rows`), each batch one vectorised CasADi evaluation per
step count (``solver.forward.batch``). A row whose case the model rejects (a validation rule, a
singular tooth stiffness, a diverging step rule) gets its ``error`` and no final state; the
sweep carries on. Each output row: ``row``, the varied inputs by path, the bends as angles,
and the final state (signs as MODEL.md 1) of the last completed step.

Running the batches on a Dask cluster is ``solver.studies.sweep_dask``; it calls :func:`run_rows`
on the same batches, so the table is the same either way.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from pydantic import ValidationError

from solver.forward import batch
from solver.model import parameters as prm
from solver.model.bends import case_angles_deg
from solver.model.case import Case
from solver.model.overrides import merge
from solver.studies.sweep_spec import (  # noqa: F401 - re-exported: the spec's names
    BEND_PATHS,
    CASE_PATHS,
    Range,
    SweepSpec,
    Values,
    case_field_paths,
)

Progress = Callable[[int, int], None]

OUTPUT_COLUMNS = (*batch.FIELDS, "steps_completed", "closed_space", "error")
"""Columns every row ends with (after ``row``, the varied inputs and the bends)."""


def _nested(overrides: dict[str, Any]) -> dict:
    out: dict = {}
    for path, value in overrides.items():
        node = out
        *parents, leaf = path.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    return out


def _error_text(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        parts = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err.get("loc", ()))
            msg = str(err.get("msg", "invalid"))
            parts.append(f"{loc + ': ' if loc else ''}{msg} ({err.get('type')})")
        return "; ".join(parts)
    return str(exc) or type(exc).__name__


def run_rows(
    case: dict,
    bends: dict[str, float],
    rows: list[dict[str, Any]],
    first_row: int = 0,
    threads: int | None = None,
) -> dict[str, list]:
    """Run ``rows`` (varied inputs ``{path: value}``) on the base ``case`` and ``bends``.

    Returns the columns of the table: ``row`` (``first_row`` + index), each varied path, the
    bends ``tip_back_deg``, ``toe_in_deg`` (angles, deg; converted from moment pairs with the
    row's case) and ``OUTPUT_COLUMNS``. Never raises for a row: a rejected row has its
    ``error`` and None outputs.
    """
    paths = list(rows[0]) if rows else []
    n = len(rows)
    tb = np.full(n, np.nan)
    ti = np.full(n, np.nan)
    cases: list[Case | None] = [None] * n
    errors: list[str | None] = [None] * n
    params: dict[str, np.ndarray] = {}
    keys: list[str | None] = [None] * n
    for i, row in enumerate(rows):
        case_part = {p: v for p, v in row.items() if not p.startswith("bends.")}
        bend = {**bends, **{p.split(".")[1]: v for p, v in row.items() if p.startswith("bends.")}}
        try:
            c = Case.model_validate(merge(case, _nested(case_part)))
            m_tb, m_ti = case_angles_deg(
                c, float(bend.get("m1_Nmm", 0.0)), float(bend.get("m2_Nmm", 0.0))
            )
            tb_i = m_tb if "m1_Nmm" in bend else float(bend.get("tip_back_deg", 0.0))
            ti_i = m_ti if "m2_Nmm" in bend else float(bend.get("toe_in_deg", 0.0))
            if not (math.isfinite(tb_i) and math.isfinite(ti_i)):
                raise ValueError("the bends must be finite")
            tb[i], ti[i] = tb_i, ti_i
            key = c.model_dump_json()
            if key not in params:
                params[key] = prm.parameter_vector(c)
            cases[i], keys[i] = c, key
        except (ValidationError, ValueError, ArithmeticError) as exc:
            errors[i] = _error_text(exc)
    out_cols: dict[str, list] = {name: [None] * n for name in OUTPUT_COLUMNS}
    by_steps: dict[int, list[int]] = {}
    for i, c in enumerate(cases):
        if c is not None:
            by_steps.setdefault(c.steps, []).append(i)
    for steps, idx in by_steps.items():
        p = np.column_stack([params[keys[i]] for i in idx])
        b = np.radians(np.vstack([tb[idx], ti[idx]]))
        rec = batch.final_records(p, b, steps, threads=threads)
        for j, i in enumerate(idx):
            if rec.error[j] is not None:
                errors[i] = rec.error[j]
                continue
            for name in batch.FIELDS:
                out_cols[name][i] = float(getattr(rec, name)[j])
            out_cols["steps_completed"][i] = int(rec.steps_completed[j])
            out_cols["closed_space"][i] = bool(rec.closed_space[j])
    out_cols["error"] = errors
    table: dict[str, list] = {"row": list(range(first_row, first_row + n))}
    for path in paths:
        table[path] = [row[path] for row in rows]
    table["tip_back_deg"] = [float(v) if math.isfinite(v) else None for v in tb]
    table["toe_in_deg"] = [float(v) if math.isfinite(v) else None for v in ti]
    table.update(out_cols)
    return table


def batches(spec: SweepSpec, batch_size: int) -> Iterator[tuple[int, list[dict[str, Any]]]]:
    """``(first_row, rows)`` of every batch of at most ``batch_size`` rows, in order."""
    rows = spec.rows()
    for start in range(0, len(rows), batch_size):
        yield start, rows[start : start + batch_size]


def concat(tables: list[dict[str, list]]) -> dict[str, list]:
    """Columns of the batch tables one after the other."""
    if not tables:
        return {}
    return {name: [v for t in tables for v in t[name]] for name in tables[0]}


DEFAULT_BATCH_ROWS = 500


def run(
    spec: SweepSpec,
    *,
    batch_size: int = DEFAULT_BATCH_ROWS,
    threads: int | None = None,
    progress: Progress | None = None,
) -> dict[str, list]:
    """The whole sweep on this machine, batch after batch; ``progress(rows_done, rows)``."""
    total = spec.row_count()
    tables = []
    done = 0
    base = spec.case.model_dump(mode="json")
    for first, rows in batches(spec, batch_size):
        tables.append(run_rows(base, spec.bends, rows, first, threads))
        done += len(rows)
        if progress is not None:
            progress(done, total)
    return concat(tables)
