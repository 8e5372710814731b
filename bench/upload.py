"""Upload throughput and completion: our client vs MAVSDK's, against our fake and MAVSDK's server.

Usage::

    python bench/upload.py            # full table (several minutes on a 2-core machine)
    python bench/upload.py --quick    # 10 and 100 items, one try per cell, short targets
    python bench/upload.py --losses 0 --tries 5 --no-targets   # clean-link rows only

Every try runs the client in a fresh process and the vehicle in another: our fake
autopilot (``mavmission fake-autopilot``, its own seeded loss on both directions) or
MAVSDK's ``mission_raw_server`` (in a helper process behind a seeded lossy UDP relay, same
loss on both directions). Each try uses a different seed; the two clients' tries alternate
(same seed, fresh vehicle each), so that the machine's drift falls on both alike. A try
counts as complete when the client reports success *and* the vehicle holds exactly the
items sent. Times cover the upload call only (our client with ``verify=False`` in the
matrix, so both clients do the same work; the target rows use verification, as the CLI
does). Items/s is the median over the completed tries.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from mavmission.mavlink.fake import read_store, spawn_fake_autopilot
from mavmission.mission.items import MissionItem

#: Upload attempts that take longer than this are stopped and counted as failed.
TRY_TIMEOUT_S = 90.0


def make_items(n: int) -> list[MissionItem]:
    return [
        MissionItem(
            seq=i,
            frame=6,
            command=16,
            current=1 if i == 0 else 0,
            autocontinue=1,
            param1=0.0,
            param2=1.0,
            param3=0.0,
            param4=float(i % 360),
            x=473977420 + 900 * i,
            y=85455940 - 400 * (i % 50),
            z=30.0 + (i % 10),
        )
        for i in range(n)
    ]


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(
        x.same_as(y, ignore_current=True) for x, y in zip(a, b, strict=True)
    )


# ---------------------------------------------------------------------- vehicles


@dataclass
class Vehicle:
    """A running vehicle: the URL a client uses and a way to read what it holds."""

    url: str  # pymavlink style, e.g. udpout:127.0.0.1:PORT
    held: Callable[[], list[MissionItem] | None]


@contextlib.contextmanager
def our_fake(
    loss: float, seed: int, dup: float = 0.0, reorder: float = 0.0, abandon: bool = False
) -> Iterator[Vehicle]:
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "held.json"
        args = ["--loss", str(loss), "--seed", str(seed), "--store", str(store)]
        args += ["--dup", str(dup), "--reorder", str(reorder)]
        if abandon:  # downloads served like MAVSDK's server, abandoned after 5 repeats
            args += ["--abandon-download", "5"]
        with spawn_fake_autopilot("udpin:127.0.0.1:0", *args, timeout_s=TRY_TIMEOUT_S + 60) as p:

            def held() -> list[MissionItem] | None:
                deadline = time.monotonic() + 2.0
                while time.monotonic() < deadline:  # the store is written right after the ACK
                    items = read_store(store)[0]
                    if items:
                        return items
                    time.sleep(0.05)
                return read_store(store)[0]

            yield Vehicle(p.url_for_client, held)


@contextlib.contextmanager
def mavsdk_server(
    loss: float, seed: int, dup: float = 0.0, reorder: float = 0.0, abandon: bool = False
) -> Iterator[Vehicle]:
    cmd = [sys.executable, __file__, "--serve-mavsdk", "--loss", str(loss), "--seed", str(seed)]
    cmd += ["--dup", str(dup), "--reorder", str(reorder)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdin is not None
    try:
        line = proc.stdout.readline()
        if not line.startswith("listening on "):
            raise RuntimeError(f"mavsdk server helper did not start: {line!r}")
        port = int(line.split(":")[-1])
        received: list[list[MissionItem]] = []

        def reader() -> None:
            assert proc.stdout is not None
            for text in proc.stdout:
                if text.startswith("incoming "):
                    raw = json.loads(text.removeprefix("incoming "))
                    received.append([MissionItem(**r) for r in raw])

        thread = threading.Thread(target=reader, daemon=True)
        thread.start()

        def held() -> list[MissionItem] | None:
            deadline = time.monotonic() + 2.0
            while not received and time.monotonic() < deadline:
                time.sleep(0.05)
            return received[-1] if received else None

        yield Vehicle(f"udpout:127.0.0.1:{port}", held)
    finally:
        with contextlib.suppress(OSError):
            proc.stdin.close()  # the helper exits when its stdin closes
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def serve_mavsdk(loss: float, seed: int, dup: float = 0.0, reorder: float = 0.0) -> int:
    """Helper process: MAVSDK mission_raw_server behind a lossy relay, until stdin closes."""
    import mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    from mavmission.mavlink.faults import FaultSpec, UdpRelay

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
    sdk = mavsdk.Mavsdk(config)
    sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    server = MissionRawServer(sdk.server_component())
    lock = threading.Lock()

    def incoming(result: Any, plan: Any, _ud: Any) -> None:
        rows = [
            {
                "seq": i.seq,
                "frame": i.frame,
                "command": i.command,
                "current": i.current,
                "autocontinue": i.autocontinue,
                "param1": i.param1,
                "param2": i.param2,
                "param3": i.param3,
                "param4": i.param4,
                "x": i.x,
                "y": i.y,
                "z": i.z,
                "mission_type": i.mission_type,
            }
            for i in plan.mission_items
        ]
        if result.name == "SUCCESS":
            with lock:
                print("incoming " + json.dumps(rows), flush=True)

    server.subscribe_incoming_mission(incoming)
    spec = FaultSpec(loss=loss, dup=dup, reorder=reorder, seed=seed)
    relay = UdpRelay(port, spec, timeout_s=TRY_TIMEOUT_S + 60)
    print(f"listening on udpin:127.0.0.1:{relay.port}", flush=True)
    sys.stdin.read()  # until the parent closes our stdin
    relay.stop()
    sdk.destroy()
    return 0


# ---------------------------------------------------------------------- clients


@contextlib.contextmanager
def mavsdk_mission_raw(url: str) -> Iterator[Any]:
    """MAVSDK's ``mission_raw`` client, as a ground station on ``url`` (pymavlink style);
    None when no autopilot appears."""
    import mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    sdk = mavsdk.Mavsdk(config)
    try:
        sdk.add_any_connection(f"udpout://{url.split(':', 1)[1]}")
        system = sdk.first_autopilot(15.0)
        yield None if system is None else MissionRaw(system)
    finally:
        sdk.destroy()


def mavsdk_upload(url: str, items: list[MissionItem]) -> tuple[bool, float, str]:
    from mavsdk.plugins.mission_raw import MissionItem as SdkItem

    with mavsdk_mission_raw(url) as raw:
        if raw is None:
            return False, 0.0, "no autopilot"
        sdk_items = [SdkItem(**{k: getattr(i, k) for k in i.__dataclass_fields__}) for i in items]
        done = threading.Event()
        outcome: list[Any] = []

        def finished(result: Any, _ud: Any) -> None:
            outcome.append(result)
            done.set()

        start = time.monotonic()
        raw.upload_mission_async(sdk_items, finished)
        if not done.wait(TRY_TIMEOUT_S):
            raw.cancel_mission_upload()
            return False, time.monotonic() - start, "stopped after the try timeout"
        elapsed = time.monotonic() - start
        ok = outcome[0].name == "SUCCESS"
        return ok, elapsed, "" if ok else outcome[0].name


def our_upload(url: str, items: list[MissionItem], *, verify: bool) -> tuple[bool, float, str]:
    from mavmission.errors import MavmissionError
    from mavmission.mavlink.connection import connect
    from mavmission.mavlink.transfers import upload_mission
    from mavmission.mission.items import Mission

    with connect(url, heartbeat_timeout_s=15.0) as conn:
        start = time.monotonic()
        try:
            upload_mission(
                conn,
                Mission(firmware=conn.firmware, items=tuple(items)),
                verify=verify,
                statustext_window_s=0.0,
            )
        except MavmissionError as exc:
            return False, time.monotonic() - start, str(exc).splitlines()[0][:60]
        return True, time.monotonic() - start, ""


# ---------------------------------------------------------------------- the runs


@dataclass
class Cell:
    tries: int = 0
    done: int = 0
    times: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def rate(self, n: int) -> str:
        if not self.times:
            return "-"
        return f"{n / statistics.median(self.times):,.0f}"

    def worst(self) -> str:
        return f"{max(self.times):.2f}" if self.times else "-"


def run_cell(
    client: str,
    vehicle: str,
    n: int,
    loss: float,
    tries: int,
    *,
    verify: bool = False,
    dup: float = 0.0,
    reorder: float = 0.0,
    abandon: bool = False,
) -> Cell:
    return run_cells(
        [client], vehicle, n, loss, tries, verify=verify, dup=dup, reorder=reorder, abandon=abandon
    )[client]


def client_try(client: str, url: str, n: int, *, verify: bool) -> tuple[bool, float, str]:
    """One upload by ``client`` in a fresh process of its own, as users run either. In the
    benchmark's own process, after MAVSDK's tries, our client measured up to a third slower
    (cause not pinned down: MAVSDK's threads do end with ``destroy()``)."""
    cmd = [sys.executable, __file__, "--client", client, "--url", url, "--items", str(n)]
    got = helper_result([*cmd, *(["--verify"] if verify else [])])
    if isinstance(got, tuple):
        return got
    return bool(got["ok"]), float(got["seconds"]), str(got["why"])


def helper_result(cmd: list[str]) -> dict[str, Any] | tuple[bool, float, str]:
    """Run a helper process that prints its outcome as one ``result {json}`` line; the
    parsed outcome, or a failed try's ``(False, seconds, why)``."""
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=TRY_TIMEOUT_S + 60)
    except subprocess.TimeoutExpired:
        return False, TRY_TIMEOUT_S, "client process did not end"
    lines = [x for x in run.stdout.splitlines() if x.startswith("result ")]
    if not lines:
        return False, 0.0, f"client process failed: {run.stderr.strip()[-80:]}"
    got: dict[str, Any] = json.loads(lines[-1].removeprefix("result "))
    return got


def run_cells(
    clients: list[str],
    vehicle: str,
    n: int,
    loss: float,
    tries: int,
    *,
    verify: bool = False,
    dup: float = 0.0,
    reorder: float = 0.0,
    abandon: bool = False,
) -> dict[str, Cell]:
    """Every client's tries, interleaved (and the order alternated per attempt), each on a
    fresh vehicle with the same seed, so that drift in the machine's speed (this VM's
    latency jumps between regimes) falls on all clients alike."""
    cells = {client: Cell() for client in clients}
    items = make_items(n)
    start_vehicle = our_fake if vehicle == "fake" else mavsdk_server
    for attempt in range(tries):
        seed = 7919 * attempt + n + int(loss * 1000)
        order = clients if attempt % 2 == 0 else clients[::-1]
        for client in order:
            cell = cells[client]
            with start_vehicle(loss, seed, dup, reorder, abandon) as v:
                ok, seconds, why = client_try(client, v.url, n, verify=verify)
                held = v.held() if ok else None
            cell.tries += 1
            if ok and held is not None and same(held, items):
                cell.done += 1
                cell.times.append(seconds)
            else:
                cell.failures.append(why or "vehicle holds something else")
    return cells


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a smaller, faster run")
    parser.add_argument("--tries", type=int, help="tries per matrix cell (default 3, quick 1)")
    parser.add_argument(
        "--losses", default="0,0.1,0.3", help="comma-separated loss rates (default 0,0.1,0.3)"
    )
    parser.add_argument("--no-targets", action="store_true", help="skip the target rows at the end")
    parser.add_argument(
        "--lossy-only",
        action="store_true",
        help="only the issue-12 lossy cells (10%% loss, 5%% duplication, 5%% reordering)",
    )
    parser.add_argument(
        "--lossy-tries", type=int, help="tries per issue-12 lossy cell (default 50, quick 3)"
    )
    parser.add_argument(
        "--lossy-vehicle",
        choices=("both", "mavsdk-server", "fake"),
        default="both",
        help="which issue-12 lossy cell(s) to run (default both)",
    )
    parser.add_argument("--serve-mavsdk", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--loss", type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--dup", type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument("--reorder", type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument("--client", choices=("ours", "mavsdk"), help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    parser.add_argument("--items", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--verify", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve_mavsdk:
        return serve_mavsdk(args.loss, args.seed, args.dup, args.reorder)
    if args.client:  # helper process: one try, result as one JSON line
        items = make_items(args.items)
        if args.client == "mavsdk":
            ok, seconds, why = mavsdk_upload(args.url, items)
        else:
            ok, seconds, why = our_upload(args.url, items, verify=args.verify)
        print("result " + json.dumps({"ok": ok, "seconds": seconds, "why": why}), flush=True)
        return 0

    sizes = [10, 100] if args.quick else [10, 100, 1000]
    losses = [float(x) for x in args.losses.split(",") if x.strip()]
    tries = args.tries or (1 if args.quick else 3)
    clients = ["ours", "mavsdk"]
    lossy_tries = args.lossy_tries or (3 if args.quick else 50)
    if args.lossy_only:
        return lossy_targets(lossy_tries, args.lossy_vehicle)

    print(f"items/s (median of completed tries), completed/tries; {tries} tries per cell")
    header = f"{'vehicle':<14}{'items':>6}{'loss':>6}"
    for c in ("ours", "mavsdk"):
        header += f"{c + ' items/s':>16}{c + ' done':>12}"
    print(header)
    print("-" * len(header))
    for vehicle in ("fake", "mavsdk-server"):
        for n in sizes:
            for loss in losses:
                row = f"{vehicle:<14}{n:>6}{loss:>6.0%}"
                cells = run_cells(clients, vehicle, n, loss, tries)
                for client in clients:
                    cell = cells[client]
                    row += f"{cell.rate(n):>16}{f'{cell.done}/{cell.tries}':>12}"
                print(row, flush=True)

    if args.no_targets:
        return 0
    print("\ntargets (issue 5), our client with verification:")
    target_tries = (3, 2) if args.quick else (10, 5)
    rows = [
        ("500 items, 10% loss, MAVSDK server", "mavsdk-server", 500, 0.1, target_tries[0], None),
        ("1000 items, 30% loss, our fake", "fake", 1000, 0.3, target_tries[1], 60.0),
    ]
    for label, vehicle, n, loss, count, limit in rows:
        cell = run_cell("ours", vehicle, n, loss, count, verify=True)
        verdict = cell.done == cell.tries and (limit is None or max(cell.times) < limit)
        print(
            f"  {label}: {cell.done}/{cell.tries} complete, worst {cell.worst()} s"
            f"{f' (limit {limit:.0f} s)' if limit else ''} -> {'MET' if verdict else 'NOT MET'}"
            + (f"; failures: {sorted(set(cell.failures))}" if cell.failures else ""),
            flush=True,
        )
    return lossy_targets(lossy_tries, args.lossy_vehicle)


def lossy_targets(tries: int, which: str = "both") -> int:
    """Issue 12: 500 items with verification through 10 % loss, 5 % duplication and 5 %
    reordering in both directions, to MAVSDK's server (behind the relay) and to our fake
    serving downloads the way MAVSDK's server does (abandoning them)."""
    print(f"\ntargets (issue 12), 500 items, verified, 10/5/5 % loss/dup/reorder, {tries} tries:")
    rows = [
        ("MAVSDK server behind the relay", "mavsdk-server", False),
        ("our fake, --abandon-download 5", "fake", True),
    ]
    for label, vehicle, abandon in rows:
        if which not in ("both", vehicle):
            continue
        cell = run_cell(
            "ours", vehicle, 500, 0.1, tries, verify=True, dup=0.05, reorder=0.05, abandon=abandon
        )
        times = sorted(cell.times)
        spread = (
            f"median {statistics.median(times):.2f} s, worst {times[-1]:.2f} s" if times else ""
        )
        verdict = "MET" if cell.done == cell.tries else "NOT MET"
        print(
            f"  {label}: {cell.done}/{cell.tries} verified; {spread} -> {verdict}"
            + (f"; failures: {sorted(set(cell.failures))}" if cell.failures else ""),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
