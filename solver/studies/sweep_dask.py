"""Sweep batches on a Dask distributed cluster (``loopbend sweep --dask``).

``address`` ``local`` starts a ``distributed.LocalCluster`` on this machine (``workers``
processes, one thread each, stopped at the end); any other address (``tcp://host:8786``)
connects to a running scheduler whose workers have loopbend installed. Each batch is
``solver.studies.sweep.run_rows`` on the same rows as the local run, one task per batch, so the
table is the same. Needs the ``sweep`` extra (``dask[distributed]``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from solver.studies.sweep import DEFAULT_BATCH_ROWS, Progress, SweepSpec, batches, concat, run_rows


@contextlib.contextmanager
def client_for(address: str, workers: int = 2) -> Iterator[object]:
    """A ``distributed.Client`` for ``address`` (``local``: a LocalCluster of ``workers``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise RuntimeError("Dask is not installed: pip install 'loopbend[sweep]'") from exc
    if address == "local":
        with (
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
    else:
        with Client(address) as client:
            yield client


def run_on(
    client: object,
    spec: SweepSpec,
    *,
    batch_size: int = DEFAULT_BATCH_ROWS,
    progress: Progress | None = None,
) -> dict[str, list]:
    """The sweep's batches as tasks of ``client`` (one per batch); the table in row order."""
    from distributed import as_completed

    total = spec.row_count()
    base = spec.case.model_dump(mode="json")
    futures = [
        client.submit(run_rows, base, spec.bends, rows, first, 1, pure=False)
        for first, rows in batches(spec, batch_size)
    ]
    order = {f.key: i for i, f in enumerate(futures)}
    tables: list[dict | None] = [None] * len(futures)
    done = 0
    for future in as_completed(futures):
        table = future.result()
        tables[order[future.key]] = table
        done += len(table["row"])
        if progress is not None:
            progress(done, total)
    return concat([t for t in tables if t is not None])


def run(
    spec: SweepSpec,
    address: str,
    *,
    batch_size: int = DEFAULT_BATCH_ROWS,
    workers: int = 2,
    progress: Progress | None = None,
) -> dict[str, list]:
    """The sweep on the cluster at ``address`` (``local``: a LocalCluster of ``workers``)."""
    with client_for(address, workers) as client:
        return run_on(client, spec, batch_size=batch_size, progress=progress)
