"""Helpers for the batch tests: seeded obstacle fields, and a real Dask cluster on loopback.

The maps are written here (never taken from /work/shared) so a user's clone runs the tests;
:func:`dask_cluster` starts real ``dask scheduler`` and ``dask worker`` processes on free
ports and always stops them, with timeouts.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
ENCLOSED = MISSIONS / "enclosed-goal.yaml"  # valid, but no path exists
ORIGIN = "{lat: 47.397742, lon: 8.545594, alt: 488.0}"
#: A map that fails validation: a negative radius (obstacles[1].radius).
BAD_MAP = f"""version: 1
origin: {ORIGIN}
start: [0, 0]
goal: [100, 100]
altitude: 20
obstacles:
  - {{center: [50, 40], radius: 5}}
  - {{center: [30, 70], radius: -3}}
"""


def field_map(seed: int, n: int, size: float = 200.0, *, clear_line: bool = False) -> str:
    """A seeded field of ``n`` circles between start (5, 5) and goal (size-5, size-5).

    A field plans in 0.3-0.7 s (the tangent search dominates even for 20 circles); with
    ``clear_line`` the circles keep off the diagonal, so the straight line is the answer at
    once: for tests about the plumbing rather than the planner.
    """
    rng = random.Random(seed)
    start, goal = (5.0, 5.0), (size - 5.0, size - 5.0)
    spread = size / (n**0.5)
    obstacles: list[str] = []
    while len(obstacles) < n:
        c = (rng.uniform(0, size), rng.uniform(0, size))
        r = rng.uniform(0.05, 0.15) * spread
        near_ends = min(math.dist(c, p) for p in (start, goal)) <= r + 3
        # distance from c to the diagonal x = y
        on_line = clear_line and abs(c[0] - c[1]) / math.sqrt(2) <= r + 2
        if not near_ends and not on_line:
            obstacles.append(f"  - {{center: [{c[0]:.2f}, {c[1]:.2f}], radius: {r:.2f}}}")
    header = f"""version: 1
name: field-{seed}
origin: {ORIGIN}
start: [{start[0]}, {start[1]}]
goal: [{goal[0]}, {goal[1]}]
altitude: 20
bounds: {{min: [0, 0], max: [{size}, {size}]}}
vehicle: {{radius: 0.3, firmware: px4}}
safety_margin: 0.5
obstacles:
"""
    return header + "\n".join(obstacles) + "\n"


def write_fields(
    folder: Path, seeds: range | list[int], n: int, *, clear_line: bool = False
) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in seeds:
        path = folder / f"field-{seed:03d}.yaml"
        path.write_text(field_map(seed, n, clear_line=clear_line))
        paths.append(path)
    return paths


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def dask_bin(name: str = "dask") -> str:
    return str(Path(sys.executable).parent / name)


def stop(proc: subprocess.Popen[bytes], timeout: float = 10.0) -> None:
    """Stop a process group we started: SIGTERM, then SIGKILL after ``timeout``."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout)


@contextlib.contextmanager
def dask_cluster(workers: int, log_dir: Path, timeout: float = 60.0) -> Iterator[str]:
    """Real ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1; yields the address.

    Both are started as docs/batch.md says: ``--preload mavmission_entry`` (pymavlink's
    ``bin/mavmission.py`` would shadow the package otherwise) and ``allowed-failures`` 1.
    Each runs in its own process
    group, so stopping it stops the nanny's worker processes too.
    """
    from distributed import Client

    port = free_tcp_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    env.pop("PYTHONPATH", None)
    common = ["--no-dashboard", "--preload", "mavmission_entry"]
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for name, args in (
            ("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(port)]),
            (
                "worker",
                [
                    "worker",
                    address,
                    "--host",
                    "127.0.0.1",
                    "--nworkers",
                    str(workers),
                    "--nthreads",
                    "1",
                    "--death-timeout",
                    str(timeout),
                ],
            ),
        ):
            with open(log_dir / f"dask-{name}.log", "wb") as log:
                procs.append(
                    subprocess.Popen(
                        [dask_bin(), *args, *common],
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL,
                        env=env,
                        start_new_session=True,
                    )
                )
        with Client(address, timeout=timeout) as client:
            client.wait_for_workers(workers, timeout=timeout)
        yield address
    finally:
        for proc in reversed(procs):
            stop(proc)


def wait_for(condition: object, timeout: float, what: str) -> None:
    """Poll ``condition()`` every 20 ms; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)
