"""The batch job behind ``mavmission batch``: find maps, skip finished ones, plan the rest.

A cluster is started (or joined) only when something is left to plan, so a ``--resume``
of a finished batch costs no cluster start-up. Rows come back in the order the maps were
given, whatever order they finished in.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from mavmission.batch.engine import (
    BatchOptions,
    BatchProgress,
    MapInput,
    MapOutcome,
    collect_maps,
    local_cluster,
    plan_many,
    read_map,
    require_distributed,
)
from mavmission.batch.output import Row, prepare_outdir, previous_outcome, record, write_summary
from mavmission.errors import ClusterError, InputError

__all__ = ["BatchReport", "check_scheduler_address", "run_batch"]


@dataclass
class BatchReport:
    """What ``mavmission batch`` prints: the summary document, the rows, the files."""

    summary: dict[str, Any]
    rows: list[Row]
    written: list[str]

    @property
    def exit_code(self) -> int:
        return int(self.summary["exit_code"])


def check_scheduler_address(address: str) -> None:
    if "://" not in address and ":" not in address:
        raise InputError(f"--scheduler {address}: expected tcp://HOST:PORT")


def run_batch(
    arguments: Sequence[str],
    outdir: str | os.PathLike[str],
    options: BatchOptions,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    map_timeout: float | None = None,
    on_progress: Callable[[BatchProgress], None] | None = None,
) -> BatchReport:
    """Plan every map in ``arguments`` (files or folders) into ``outdir``; never raises for
    one map's failure. Raises bad input (exit 2) before anything is planned, and
    :class:`ClusterError` (exit 4) when the scheduler cannot be reached or goes away."""
    require_distributed()
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1 (got {workers})")
    if workers is not None and scheduler is not None:
        raise InputError("--workers sizes a local cluster; with --scheduler the cluster's own")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    maps = collect_maps(arguments)
    out = prepare_outdir(outdir)
    t0 = time.perf_counter()

    ready: list[MapOutcome] = []
    todo: list[tuple[str, str]] = []
    for name, source in maps:
        item = read_map(name, source)
        if isinstance(item, MapOutcome):
            ready.append(item)
        elif resume and (done := previous_outcome(out, item, options)) is not None:
            ready.append(done)
        else:
            todo.append((name, source))

    def inputs() -> Iterator[MapInput | MapOutcome]:
        yield from ready
        for name, source in todo:  # read again when it goes: texts are not all kept
            yield read_map(name, source)

    rows: list[Row] = []
    where, count = "none (nothing to plan)", 0
    if not todo:
        for outcome in ready:
            rows.append(record(out, outcome, options))
            if on_progress is not None:
                failed = sum(1 for r in rows if not r.has_mission)
                on_progress(BatchProgress(len(maps), len(rows), failed, 0))
    else:
        client, cluster, where = _connect(scheduler, workers)
        try:
            for outcome in plan_many(
                inputs(),
                client,
                options=options,
                map_timeout=map_timeout,
                on_progress=on_progress,
                total=len(maps),
            ):
                rows.append(record(out, outcome, options))
            count = len(client.scheduler_info().get("workers", {}))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    order = {name: i for i, (name, _) in enumerate(maps)}
    rows.sort(key=lambda r: order[r.name])
    meta = {"cluster": where, "workers": count, "wall_s": round(time.perf_counter() - t0, 3)}
    doc, written = write_summary(out, rows, meta)
    return BatchReport(doc, rows, written)


def _connect(scheduler: str | None, workers: int | None) -> tuple[Any, Any, str]:
    """(client, local cluster or None, where) for ``--scheduler`` or a local cluster."""
    from distributed import Client

    if scheduler is None:
        cluster = local_cluster(workers)
        return Client(cluster), cluster, "local"
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, ValueError, TypeError) as exc:
        raise ClusterError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    return client, None, scheduler
