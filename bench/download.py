"""Download throughput on a clean link: our client vs MAVSDK's, from our fake and MAVSDK's server.

Usage::

    python bench/download.py                # 10, 100, 1000 items, 5 tries per cell
    python bench/download.py --tries 9 --sizes 100

Verification after every upload is a download, so this is also what ``--verify`` (the
default) adds to an upload. Each try starts a fresh vehicle (as in ``bench/upload.py``),
loads it with the items by an upload that is not timed, then downloads the mission list
with one client in a fresh process of its own; the two clients' tries alternate. A try
counts when the client got exactly the items uploaded. Items/s is the median over the
counted tries.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import threading
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from upload import (
    TRY_TIMEOUT_S,
    helper_result,
    make_items,
    mavsdk_mission_raw,
    mavsdk_server,
    our_fake,
    our_upload,
    same,
)

from mavmission.mission.items import MissionItem


def mavsdk_download(url: str) -> tuple[bool, float, list[MissionItem] | str]:
    with mavsdk_mission_raw(url) as raw:
        if raw is None:
            return False, 0.0, "no autopilot"
        done = threading.Event()
        outcome: list[Any] = []

        def finished(result: Any, got: Any, _ud: Any) -> None:
            outcome.append((result, got))
            done.set()

        start = time.monotonic()
        raw.download_mission_async(finished)
        if not done.wait(TRY_TIMEOUT_S):
            raw.cancel_mission_download()
            return False, time.monotonic() - start, "stopped after the try timeout"
        elapsed = time.monotonic() - start
        result, got = outcome[0]
        if result.name != "SUCCESS":
            return False, elapsed, result.name
        fields = MissionItem.__dataclass_fields__
        return True, elapsed, [MissionItem(**{k: getattr(i, k) for k in fields}) for i in got]


def our_download(url: str) -> tuple[bool, float, list[MissionItem] | str]:
    from mavmission.errors import MavmissionError
    from mavmission.mavlink.connection import connect
    from mavmission.mavlink.transfers import download_mission
    from mavmission.mission.items import MissionType

    with connect(url, heartbeat_timeout_s=15.0) as conn:
        start = time.monotonic()
        try:
            mission = download_mission(conn, types=(MissionType.MISSION,))
        except MavmissionError as exc:
            return False, time.monotonic() - start, str(exc).splitlines()[0][:60]
        return True, time.monotonic() - start, list(mission.items)


def client_try(client: str, url: str) -> tuple[bool, float, list[MissionItem] | str]:
    got = helper_result([sys.executable, __file__, "--client", client, "--url", url])
    if isinstance(got, tuple):
        return got
    what = got["items"]
    items = [MissionItem(**r) for r in what] if isinstance(what, list) else str(what)
    return bool(got["ok"]), float(got["seconds"]), items


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tries", type=int, default=5, help="tries per cell (default 5)")
    parser.add_argument("--sizes", default="10,100,1000", help="item counts (default 10,100,1000)")
    parser.add_argument("--client", choices=("ours", "mavsdk"), help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.client:  # helper process: one download, result as one JSON line
        download = mavsdk_download if args.client == "mavsdk" else our_download
        ok, seconds, got = download(args.url)
        rows = [dataclasses.asdict(i) for i in got] if isinstance(got, list) else got
        print("result " + json.dumps({"ok": ok, "seconds": seconds, "items": rows}), flush=True)
        return 0

    clients = ["ours", "mavsdk"]
    print(f"download items/s (median of counted tries), counted/tries; {args.tries} tries per cell")
    header = f"{'vehicle':<14}{'items':>6}" + "".join(
        f"{c + ' items/s':>16}{'done':>7}" for c in clients
    )
    print(header)
    print("-" * len(header))
    for vehicle, start_vehicle in (("fake", our_fake), ("mavsdk-server", mavsdk_server)):
        for n in [int(x) for x in args.sizes.split(",") if x.strip()]:
            items = make_items(n)
            times: dict[str, list[float]] = {c: [] for c in clients}
            for attempt in range(args.tries):
                for client in clients if attempt % 2 == 0 else clients[::-1]:
                    with start_vehicle(0.0, attempt) as v:
                        if not our_upload(v.url, items, verify=True)[0]:
                            continue  # not loaded: nothing to time
                        ok, seconds, got = client_try(client, v.url)
                    if ok and isinstance(got, list) and same(got, items):
                        times[client].append(seconds)
            row = f"{vehicle:<14}{n:>6}"
            for c in clients:
                rate = f"{n / statistics.median(times[c]):,.0f}" if times[c] else "-"
                row += f"{rate:>16}{f'{len(times[c])}/{args.tries}':>7}"
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
