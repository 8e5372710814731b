"""The batch engine: maps go to Dask workers as text, results come back as data.

Each map is one Dask task running :func:`plan_map`, which is the main job
(:func:`mavmission.pipeline.run_job`) on a map parsed from text, with its files written to a
private temporary folder on the worker and read back into the result. So workers need the
package but not the map files or the output folder, and the client alone writes files.

Faults are values, as in the planner: a bad map, no path, a timeout and a worker that died
come back as a :class:`MapOutcome` with a status, never as an exception out of
:func:`plan_many`. ``distributed`` is imported inside the functions that need it.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import queue
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence, Sized
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavmission.errors import ClusterError, InputError, MavmissionError, NoPathError

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = [
    "FILE_NAMES",
    "STATUSES",
    "BatchOptions",
    "BatchProgress",
    "MapInput",
    "MapOutcome",
    "collect_maps",
    "plan_many",
    "plan_map",
    "read_map",
    "require_distributed",
]

#: What each output kind is called inside ``OUTDIR/<map name>/``.
FILE_NAMES = {
    "plan": "mission.plan",
    "wpl": "mission.waypoints",
    "geojson": "mission.geojson",
    "plot": "plan.png",
}
#: Every status a map can end with, and whether it yields a mission.
STATUSES = ("ok", "timeout", "no_path", "bad_input", "failed")
MAP_SUFFIXES = (".yaml", ".yml")
#: Maps on the cluster per worker thread. One: Dask blames a worker's death on every task
#: assigned to it, running or only waiting there, so a map must not wait on a worker, or a
#: death would cost it one of its two tries although it never ran. The rest wait with the
#: client (and are read from disk only when they go). The price is one loopback round trip
#: per map between two maps on a worker (docs/batch.md measures it).
IN_FLIGHT_PER_THREAD = 1
#: Starts of one map the client accepts: the first try and one retry after a worker died.
MAX_ATTEMPTS = 2
INSTALL_HINT = "pip install 'mavmission[batch]'"


def require_distributed() -> None:
    """Fail as bad input (exit 2), saying how to install, when Dask is missing."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError(
            f"batch needs Dask's 'distributed' package, which is not installed: {INSTALL_HINT}"
        ) from None


@dataclass(frozen=True)
class BatchOptions:
    """The per-map options of ``plan`` that make sense for a batch (``None``: the map's)."""

    algorithm: str | None = None
    turn_cost: float | None = None
    time_limit: float | None = None
    fence: bool = True
    altitude_frame: str | None = None
    #: Mission files to write: a subset of ("plan", "wpl", "geojson").
    files: tuple[str, ...] = ("plan",)
    plot: bool = False

    def __post_init__(self) -> None:
        unknown = [f for f in self.files if f not in FILE_NAMES or f == "plot"]
        if unknown:
            raise InputError(
                f"--files: unknown kind {unknown[0]!r}; expected a comma-separated subset of "
                "plan, wpl, geojson"
            )

    def fingerprint(self) -> dict[str, Any]:
        """What ``--resume`` compares: a result planned with other options is planned again."""
        out = asdict(self)
        out["files"] = sorted(self.files)
        return out


@dataclass(frozen=True)
class MapInput:
    """One map as it travels: its output folder name, where it came from and its text."""

    name: str
    source: str
    text: str
    sha256: str

    @classmethod
    def from_text(cls, name: str, source: str, text: str) -> MapInput:
        return cls(name, source, text, hashlib.sha256(text.encode("utf-8")).hexdigest())


@dataclass
class MapOutcome:
    """What became of one map; ``result`` is the ``plan --json`` object when there is one."""

    name: str
    source: str
    sha256: str
    status: str
    result: dict[str, Any] | None = None
    #: Output file name (see :data:`FILE_NAMES`) -> content, to be written by the client.
    files: dict[str, bytes] = field(default_factory=dict)
    error: str = ""
    worker: str = ""
    attempts: int = 1
    #: Wall-clock seconds of the task on its worker.
    seconds: float = 0.0
    #: Read back from an earlier run's result.json (``--resume``), not planned now.
    resumed: bool = False

    @property
    def has_mission(self) -> bool:
        return self.result is not None and "path" in self.result


@dataclass(frozen=True)
class BatchProgress:
    """Counts for a progress display; ``failed`` is finished without a mission."""

    total: int
    done: int
    failed: int
    running: int
    #: Starts of maps on workers so far, retries after a worker died included.
    started: int = 0


# --------------------------------------------------------------------------- inputs


def collect_maps(arguments: Sequence[str]) -> list[tuple[str, str]]:
    """(name, path) for every map named or found (``*.yaml``, ``*.yml``) in a folder.

    The name, the file's stem, is the output folder: two maps with one name are refused
    here (exit 2) rather than one silently overwriting the other. A missing file is not
    refused here: it becomes that map's ``bad_input`` and the others still run.
    """
    found: list[tuple[str, str]] = []
    for arg in arguments:
        path = Path(arg)
        if path.is_dir():
            inside = sorted(
                p for p in path.iterdir() if p.suffix.lower() in MAP_SUFFIXES and p.is_file()
            )
            if not inside:
                raise InputError(f"{arg}: no map files (*.yaml, *.yml) in this folder")
            found += [(p.stem, os.fspath(p)) for p in inside]
        else:
            found.append((path.stem, arg))
    seen: dict[str, str] = {}
    for name, source in found:
        if name in seen:
            raise InputError(
                f"{source}: map name {name!r} is also the name of {seen[name]}; each map "
                "gets the folder OUTDIR/<file name without suffix>, so names must differ"
            )
        if name in ("", ".", "..") or name.startswith("summary."):
            raise InputError(f"{source}: {name!r} cannot be an output folder name")
        seen[name] = source
    return found


def read_map(name: str, source: str) -> MapInput | MapOutcome:
    """Read one map file as text, or the ``bad_input`` outcome that says why it cannot be."""
    from mavmission.world.mapfile import MAX_FILE_BYTES

    try:
        size = os.stat(source).st_size
        if size > MAX_FILE_BYTES:
            problem = f"file is {size / 1e6:.1f} MB, over the {MAX_FILE_BYTES / 1e6:.0f} MB limit"
            return MapOutcome(name, source, "", "bad_input", error=f"{source}: {problem}")
        data = Path(source).read_bytes()
    except FileNotFoundError:
        return MapOutcome(name, source, "", "bad_input", error=f"{source}: file not found")
    except OSError as exc:
        error = f"{source}: cannot read file: {exc.strerror}"
        return MapOutcome(name, source, "", "bad_input", error=error)
    digest = hashlib.sha256(data).hexdigest()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        error = f"{source}: not UTF-8 text (bad byte at offset {exc.start})"
        return MapOutcome(name, source, digest, "bad_input", error=error)
    return MapInput(name, source, text, digest)


# --------------------------------------------------------------------------- one map


def plan_map(item: MapInput, options: BatchOptions, topic: str | None = None) -> MapOutcome:
    """Run the main job on one map, anywhere: in this process or as a Dask task.

    The files go to a temporary folder of this process and come back as bytes. On a worker
    it first tells the client (event ``topic``) that it started, so the client can count
    running maps, see retries and enforce ``map_timeout``.
    """
    t0 = time.perf_counter()
    worker = _announce(topic)
    outcome = _run(item, options)
    outcome.worker = worker
    outcome.seconds = time.perf_counter() - t0
    return outcome


def _announce(topic: str | None) -> str:
    try:
        from distributed import get_worker

        me = get_worker()
    except (ImportError, ValueError):
        return "local"
    if topic is not None:
        me.log_event(topic, {"key": me.get_current_task(), "worker": me.address})
    return str(me.address)


def _run(item: MapInput, options: BatchOptions) -> MapOutcome:
    from mavmission.pipeline import JobOptions, run_job
    from mavmission.planning.problem import PlanStatus
    from mavmission.world.mapfile import parse_map

    def outcome(status: str, **kw: Any) -> MapOutcome:
        return MapOutcome(item.name, item.source, item.sha256, status, **kw)

    try:
        spec = parse_map(item.text, item.source)
        with tempfile.TemporaryDirectory(prefix="mavmission-batch-") as tmp:
            where = {kind: os.path.join(tmp, FILE_NAMES[kind]) for kind in options.files}
            job = JobOptions(
                algorithm=options.algorithm,
                turn_cost=options.turn_cost,
                time_limit=options.time_limit,
                fence=options.fence,
                altitude_frame=options.altitude_frame,
                plan_file=where.get("plan"),
                wpl_file=where.get("wpl"),
                geojson_file=where.get("geojson"),
                plot_file=os.path.join(tmp, FILE_NAMES["plot"]) if options.plot else None,
            )
            report = run_job(spec, job)
            written = [*report.files, *([report.plot] if report.plot else [])]
            files = {os.path.basename(p): Path(p).read_bytes() for p in written}
    except NoPathError as exc:
        result = exc.details or {"error": "no_path", "reason": exc.reason}
        timed_out = result.get("status") == PlanStatus.TIMEOUT.value
        return outcome("timeout" if timed_out else "no_path", result=result, error=str(exc))
    except MavmissionError as exc:
        return outcome("bad_input" if isinstance(exc, InputError) else "failed", error=str(exc))
    except Exception as exc:  # a bug: keep the batch going, say where
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        error = (
            f"internal error: {type(exc).__name__}: {exc} "
            f"({Path(frame.filename).name}:{frame.lineno})"
        )
        return outcome("failed", error=error)
    result = report.to_json()
    result["files"] = [os.path.basename(p) for p in report.files]
    result["plot"] = None if report.plot is None else os.path.basename(report.plot)
    if report.result.status is PlanStatus.TIMEOUT:
        note = f"time limit reached: the best path found in {report.result.time_s:.1f} s is used"
        return outcome("timeout", result=result, files=files, error=note)
    return outcome("ok", result=result, files=files)


# --------------------------------------------------------------------------- many maps


def plan_many(
    maps: Iterable[MapInput | MapOutcome | str | os.PathLike[str]],
    client: Client | None = None,
    *,
    options: BatchOptions | None = None,
    workers: int | None = None,
    map_timeout: float | None = None,
    on_progress: Callable[[BatchProgress], None] | None = None,
    total: int | None = None,
) -> Iterator[MapOutcome]:
    """Plan every map on a Dask cluster; yield each :class:`MapOutcome` as it completes.

    Without ``client`` a ``LocalCluster`` of ``workers`` processes (default: one per core)
    with one thread each runs for the life of the iterator. Maps are read lazily, and only
    :data:`IN_FLIGHT_PER_THREAD` per worker thread are on the cluster at a time. A worker
    that dies mid-map gets the map retried once elsewhere; a second death makes it
    ``failed``. A map still running ``map_timeout`` seconds after it started is reported as
    ``timeout`` and its worker restarted (when it has a nanny). An item that is already a
    :class:`MapOutcome` (an unreadable file, a resumed map) is passed through as it comes.
    ``total`` sizes ``on_progress`` when ``maps`` is an iterator.
    """
    require_distributed()
    opts = options or BatchOptions()
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1 (got {workers})")
    if map_timeout is not None and not map_timeout > 0:
        raise InputError(f"--map-timeout must be positive (got {map_timeout})")
    if total is None:
        total = len(maps) if isinstance(maps, Sized) else 0
    items = (_as_input(m) for m in maps)
    if client is not None:
        yield from _Run(client, opts, map_timeout, on_progress, total).run(items)
        return
    from distributed import Client as DaskClient

    with local_cluster(workers) as cluster, DaskClient(cluster) as own:
        yield from _Run(own, opts, map_timeout, on_progress, total).run(items)


#: Dask settings for a batch's ``LocalCluster`` (docs/batch.md gives them for a cluster of
#: your own). A map whose worker died gets one more try (on other clusters the client
#: enforces it too: it cancels a third start). And no ``MALLOC_TRIM_THRESHOLD_`` for the
#: workers: Dask's default (64 kB) fixes glibc's mmap threshold, so every numpy array over
#: 128 kB is mapped and unmapped again, and the planner needed 1.5x the CPU time of the
#: same job in a plain process (measured: 7.6 s against 5.1 s for four maps). And a quieter
#: worker event loop (no statistical profiler every 10 ms, a 1 s tick and memory check):
#: its wake-ups take the GIL from the planner; -10 % CPU time per map, measured.
CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.scheduler.allowed-failures": MAX_ATTEMPTS - 1,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_cluster(workers: int | None = None) -> Any:
    """A ``LocalCluster`` on loopback: processes, one thread each, a retry after a death."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(CLUSTER_CONFIG):
        return LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # Workers import the job's stages when they start (mavmission_entry.dask_setup).
            preload=["mavmission_entry"],
            # Even without a dashboard the scheduler serves HTTP (health, metrics), on 8787
            # unless told otherwise: a free loopback port, so that two batches (or a batch
            # beside a notebook's cluster) never collide or warn.
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
        )


def _as_input(
    item: MapInput | MapOutcome | str | os.PathLike[str],
) -> MapInput | MapOutcome:
    if isinstance(item, MapInput | MapOutcome):
        return item
    source = os.fspath(item)
    return read_map(Path(source).stem, source)


@dataclass
class _Task:
    item: MapInput
    future: Future
    #: client-clock times the task started on a worker (one per attempt), and where
    starts: list[float] = field(default_factory=list)
    workers: list[str] = field(default_factory=list)


class _Run:
    """One batch on one client: a window of futures, start events, retries and timeouts."""

    def __init__(
        self,
        client: Client,
        options: BatchOptions,
        map_timeout: float | None,
        on_progress: Callable[[BatchProgress], None] | None,
        total: int = 0,
    ) -> None:
        self.client = client
        self.options = options
        self.map_timeout = map_timeout
        self.on_progress = on_progress
        self.topic = f"mavmission-batch-{uuid.uuid4().hex}"
        #: ("start", client time, event message) and ("done", 0, key), from Dask's threads.
        self.inbox: queue.Queue[tuple[str, float, Any]] = queue.Queue()
        self.tasks: dict[str, _Task] = {}
        self.total = total
        self.done = 0
        self.failed = 0
        self.started = 0
        self._threads_now, self._threads_at = 1, -math.inf

    def run(self, items: Iterator[MapInput | MapOutcome]) -> Iterator[MapOutcome]:
        self.client.subscribe_topic(self.topic, self._on_start)
        try:
            exhausted = False
            while True:
                window = IN_FLIGHT_PER_THREAD * self._threads()
                while not exhausted and len(self.tasks) < window:
                    nxt = next(items, None)
                    if nxt is None:
                        exhausted = True
                    elif isinstance(nxt, MapOutcome):
                        yield self._finished(nxt)
                    else:
                        self._submit(nxt)
                if not self.tasks and exhausted:
                    return
                self._report()
                for key in self._wait(0.25):
                    task = self.tasks.pop(key, None)
                    if task is not None:
                        yield self._finished(self._collect(task))
                if self.client.status in ("closing", "closed"):
                    raise ClusterError(
                        f"lost the Dask scheduler {self.client.scheduler.address} with "
                        f"{len(self.tasks)} maps on it; the maps written so far stay, "
                        "--resume continues"
                    )
                yield from self._enforce_limits()
        finally:
            for task in self.tasks.values():
                task.future.cancel()
            self.client.unsubscribe_topic(self.topic)

    def _threads(self) -> int:
        """Worker threads on the cluster (it may grow or shrink), asked at most once a second."""
        now = time.monotonic()
        if now - self._threads_at > 1.0:
            workers = self.client.scheduler_info().get("workers", {})
            self._threads_now = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
            self._threads_at = now
        return self._threads_now

    def _submit(self, item: MapInput) -> None:
        key = f"mavmission-plan-{item.name}-{uuid.uuid4().hex[:12]}"
        future = self.client.submit(plan_map, item, self.options, self.topic, key=key)
        self.tasks[key] = _Task(item, future)
        future.add_done_callback(lambda f: self.inbox.put(("done", 0.0, f.key)))

    def _on_start(self, event: tuple[float, Any]) -> None:
        # Runs on the client's event loop thread: hand over, never touch state here.
        self.inbox.put(("start", time.monotonic(), event[1]))

    def _wait(self, timeout: float) -> list[str]:
        """Keys of the tasks that finished, waiting up to ``timeout`` for the first news."""
        finished: list[str] = []
        block = True
        while True:
            try:
                kind, at, payload = self.inbox.get(block, timeout)
            except queue.Empty:
                return finished
            block = False
            if kind == "done":
                finished.append(str(payload))
                continue
            task = self.tasks.get(str(payload.get("key")))
            if task is not None:
                self.started += 1
                task.starts.append(at)
                task.workers.append(str(payload.get("worker", "")))

    def _collect(self, task: _Task) -> MapOutcome:
        item = task.item
        attempts = max(1, len(task.starts))
        try:
            if task.future.cancelled():  # not by us: ours are out of self.tasks already
                raise RuntimeError("the cluster cancelled the task (scheduler restarted?)")
            outcome: MapOutcome = task.future.result()
        except Exception as exc:
            return MapOutcome(
                item.name,
                item.source,
                item.sha256,
                "failed",
                error=_describe_failure(exc),
                worker=task.workers[-1] if task.workers else "",
                attempts=attempts,
            )
        outcome.attempts = attempts
        return outcome

    def _enforce_limits(self) -> Iterator[MapOutcome]:
        now = time.monotonic()
        for key, task in list(self.tasks.items()):
            item = task.item
            worker = task.workers[-1] if task.workers else ""
            if len(task.starts) > MAX_ATTEMPTS:
                # A scheduler that allows more retries than we do (its allowed-failures).
                del self.tasks[key]
                task.future.cancel()
                self._restart(worker)
                error = f"its worker died {MAX_ATTEMPTS} times while planning it"
                yield self._finished(
                    MapOutcome(
                        item.name,
                        item.source,
                        item.sha256,
                        "failed",
                        error=error,
                        worker=task.workers[-2],
                        attempts=MAX_ATTEMPTS,
                    )
                )
            elif (
                self.map_timeout is not None
                and task.starts
                and now - task.starts[-1] > self.map_timeout
            ):
                del self.tasks[key]
                task.future.cancel()
                self._restart(worker)
                error = f"no result {self.map_timeout:g} s after it started (--map-timeout)"
                yield self._finished(
                    MapOutcome(
                        item.name,
                        item.source,
                        item.sha256,
                        "timeout",
                        error=error,
                        worker=worker,
                        attempts=len(task.starts),
                    )
                )

    def _restart(self, worker: str) -> None:
        """Free a worker stuck on a cancelled map (a running task cannot be interrupted).

        In a thread: a restart takes seconds, and the batch goes on meanwhile.
        """
        if not worker:
            return

        def restart() -> None:
            # No nanny, or already gone: then it finishes the map on its own.
            with contextlib.suppress(Exception):
                self.client.restart_workers([worker], timeout=60, raise_for_error=False)

        threading.Thread(target=restart, name=f"restart {worker}", daemon=True).start()

    def _finished(self, outcome: MapOutcome) -> MapOutcome:
        self.done += 1
        if not outcome.has_mission:
            self.failed += 1
        self._report()
        return outcome

    def _report(self) -> None:
        if self.on_progress is None:
            return
        running = sum(1 for t in self.tasks.values() if t.starts)
        total = max(self.total, self.done + len(self.tasks))
        progress = BatchProgress(total, self.done, self.failed, running, self.started)
        self.on_progress(progress)


def _describe_failure(exc: BaseException) -> str:
    """One line for a task that did not return: a dead worker, or workers without mavmission."""
    name = type(exc).__name__
    if name == "KilledWorker":
        return f"its worker died {MAX_ATTEMPTS} times while planning it"
    text = f"{name}: {exc}"
    if isinstance(exc, ImportError | AttributeError) and "mavmission" in str(exc):
        text += (
            "; the workers cannot import mavmission: install it there and start them with "
            "`dask worker --preload mavmission_entry ...` (see docs/batch.md)"
        )
    return text
