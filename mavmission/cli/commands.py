"""Command-line interface: the only place that prints, and where errors become exit codes.

Exit codes: 0 success; 1 internal error; 2 bad input (map, file, option); 3 no path;
4 link failure (no heartbeat, timeout, NACK, verification mismatch).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

from mavmission import __version__
from mavmission.errors import MavmissionError

__all__ = ["build_parser", "main"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NO_PATH = 3
EXIT_LINK = 4

Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with our prefix; usage errors are bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"mavmission: error: {message}\n")
        raise SystemExit(EXIT_INPUT)


def err(message: str) -> None:
    sys.stderr.write(f"mavmission: error: {message}\n")


# --------------------------------------------------------------------------- validate


def _add_validate(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "validate",
        help="check obstacle maps and obstacle files and print a one-line summary of each",
        description=(
            "Validate obstacle maps (YAML v1) and obstacle files (GeoJSON .geojson/.json, KML "
            ".kml, QGroundControl .plan geofences; a file on its own is read around its first "
            "vertex). Exit 0 when all are valid, 2 otherwise. Notes (holes filled, features "
            "skipped) go to stderr."
        ),
    )
    p.add_argument(
        "maps", nargs="+", metavar="FILE", help="map files (.yaml) or obstacle files to check"
    )
    p.add_argument(
        "--corridor-radius",
        type=_pos_float,
        default=None,
        metavar="M",
        help="half-width of lines (power lines, fences) that carry no radius of their own",
    )
    p.set_defaults(handler=_cmd_validate)


def _cmd_validate(args: argparse.Namespace) -> int:
    import os

    from mavmission.world import IMPORT_SUFFIXES
    from mavmission.world.mapfile import load_map

    status = EXIT_OK
    for path in args.maps:
        try:
            if os.path.splitext(path)[1].lower() in IMPORT_SUFFIXES:
                from mavmission.world.imports import load_obstacles

                layer = load_obstacles(path, corridor_radius=args.corridor_radius)
                notes = [f"{path}: {n}" for n in layer.notes]
                print(f"{path}: ok: {layer.summary()}" + _noted(notes))
                _print_notes(notes)
                continue
            spec = load_map(path)
        except MavmissionError as exc:
            err(str(exc))
            status = EXIT_INPUT
            continue
        kinds = ""
        if spec.polygons or spec.corridors:
            parts = [(len(spec.obstacles), "circles"), (len(spec.polygons), "polygons")]
            parts.append((len(spec.corridors), "corridors"))
            kinds = " (" + ", ".join(f"{n} {what}" for n, what in parts if n) + ")"
        total = len(spec.obstacles) + len(spec.polygons) + len(spec.corridors)
        from mavmission.planning.problem import dropped_note

        dropped = dropped_note(spec)
        print(
            f"{path}: ok: {spec.dim}D, {total} obstacles{kinds}, "
            f"start-goal distance {spec.start_goal_distance():.1f} m, "
            f"firmware {spec.vehicle.firmware}"
            + (f"; {dropped}" if dropped else "")
            + _noted(spec.notes)
        )
        _print_notes(spec.notes)
    return status


def _noted(notes: Sequence[str]) -> str:
    return f"; {len(notes)} note{'s' if len(notes) != 1 else ''}" if notes else ""


def _print_notes(notes: Sequence[str]) -> None:
    for note in notes:
        sys.stderr.write(f"mavmission: note: {note}\n")


# --------------------------------------------------------------------------- planner


def _nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def _pos_float(text: str) -> float:
    value = _nonneg_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _lat_lon(text: str) -> tuple[float, ...]:
    """``LAT,LON`` or ``LAT,LON,ALT`` (degrees, metres AMSL)."""
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected LAT,LON in degrees, got {text!r}")
    if not -90 <= values[0] <= 90 or not -180 <= values[1] <= 180:
        raise argparse.ArgumentTypeError(
            f"expected a latitude in [-90, 90] and a longitude in [-180, 180], got {text!r}"
        )
    return values


# --------------------------------------------------------------------------- mission files


def _add_convert(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "convert",
        help="convert a mission between .plan and QGC WPL 110 (.waypoints)",
        description=(
            "Read a mission file and write it in the format given by OUT's suffix (.plan; "
            ".waypoints/.wpl/.txt for QGC WPL 110). Exit 2 and write nothing on bad input."
        ),
    )
    p.add_argument("input", metavar="IN", help="mission file to read")
    p.add_argument("output", metavar="OUT", help="mission file to write")
    p.add_argument(
        "--firmware",
        choices=("px4", "ardupilot"),
        help="flavour to write (default: the .plan's firmwareType; ardupilot for WPL input)",
    )
    p.set_defaults(handler=_cmd_convert)


def _cmd_convert(args: argparse.Namespace) -> int:
    from mavmission.files.missionfile import (
        lost_in,
        read_mission_file,
        render_mission,
        write_output,
    )

    mission = read_mission_file(args.input, firmware=args.firmware)
    text = render_mission(args.output, mission)
    for note in mission.warnings:
        sys.stderr.write(f"mavmission: warning: {note}\n")
    for note in lost_in(args.output, mission):
        sys.stderr.write(f"mavmission: warning: {note}; use a .plan file to keep it\n")
    write_output(args.output, text)
    print(
        f"{args.output}: {len(mission.items)} mission items, {len(mission.fence)} fence items, "
        f"{len(mission.rally)} rally points ({mission.firmware}, {mission.altitude_frame} altitude)"
    )
    return EXIT_OK


def _add_show(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "show",
        help="print the items of a mission file as a table",
        description="Print a .plan or QGC WPL 110 file's items: seq, command, frame, "
        "lat, lon, alt and params.",
    )
    p.add_argument("file", metavar="FILE", help="mission file (.plan, .waypoints, .wpl, .txt)")
    p.add_argument(
        "--firmware",
        choices=("px4", "ardupilot"),
        help="how to read a WPL file's line 0 (default ardupilot: it is item 0, home)",
    )
    p.set_defaults(handler=_cmd_show)


def _cmd_show(args: argparse.Namespace) -> int:
    from mavmission.cli.tables import print_mission
    from mavmission.files.missionfile import read_mission_file

    mission = read_mission_file(args.file, firmware=args.firmware)
    print_mission(mission, title=args.file)
    for note in mission.warnings:
        sys.stderr.write(f"mavmission: warning: {note}\n")
    return EXIT_OK


# --------------------------------------------------------------------------- link


def _add_link_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key: 64 hex digits, or a passphrase (hashed with SHA-256 "
        "as MAVProxy does)",
    )
    p.add_argument("--target-system", type=int, metavar="N", help="vehicle system id")
    p.add_argument("--target-component", type=int, metavar="N", help="vehicle component id")
    p.add_argument(
        "--timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the vehicle heartbeat, and without progress during a "
        "transfer, before giving up (default 10)",
    )


def _add_upload(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "upload",
        help="upload a .plan or .waypoints file to a vehicle and verify it",
        description="Upload the mission (and fence and rally) of FILE over the MAVLink "
        "mission protocol, then read it back and compare. Exit 4 on link failures.",
    )
    p.add_argument("file", metavar="FILE", help="mission file (.plan or .waypoints)")
    p.add_argument(
        "url", metavar="URL", help="udpin:HOST:PORT, udpout:, tcp:, tcpin: or DEVICE[,BAUD]"
    )
    p.add_argument("--no-verify", action="store_true", help="skip the read-back check")
    _add_link_options(p)
    p.set_defaults(handler=_cmd_upload)


def _add_download(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "download",
        help="download the vehicle's mission to a .plan or .waypoints file",
        description="Download the mission, fence and rally lists and write them to FILE.",
    )
    p.add_argument(
        "url", metavar="URL", help="udpin:HOST:PORT, udpout:, tcp:, tcpin: or DEVICE[,BAUD]"
    )
    p.add_argument("-o", "--output", required=True, metavar="FILE", help=".plan or .waypoints")
    _add_link_options(p)
    p.set_defaults(handler=_cmd_download)


def _add_clear(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "clear",
        help="clear the vehicle's mission, fence and rally lists",
        description="Send MISSION_CLEAR_ALL (all lists) and wait for the vehicle's ACK.",
    )
    p.add_argument(
        "url", metavar="URL", help="udpin:HOST:PORT, udpout:, tcp:, tcpin: or DEVICE[,BAUD]"
    )
    _add_link_options(p)
    p.set_defaults(handler=_cmd_clear)


def _link_setup(args: argparse.Namespace) -> tuple[Any, Any]:
    """Validate URL, key and timeout before any socket opens (bad input exits 2)."""
    from mavmission.errors import InputError
    from mavmission.mavlink.protocol import Timing
    from mavmission.mavlink.signing import load_signing_key
    from mavmission.mavlink.url import parse_url

    parse_url(args.url)
    if not args.timeout > 0:
        raise InputError(f"--timeout must be positive (got {args.timeout})")
    for name in ("target_system", "target_component"):
        value = getattr(args, name)
        if value is not None and not 1 <= value <= 255:
            raise InputError(f"--{name.replace('_', '-')} must be 1-255 (got {value})")
    key = load_signing_key(args.signing_key) if args.signing_key else None
    return key, Timing(silence_s=args.timeout)


def _connect(args: argparse.Namespace, key: bytes | None) -> Any:
    """Open ``args.url`` with the shared link options (heartbeat wait, target ids)."""
    from mavmission.mavlink.connection import connect

    return connect(
        args.url,
        signing_key=key,
        heartbeat_timeout_s=args.timeout,
        target_system=args.target_system,
        target_component=args.target_component,
    )


class _ProgressView:
    """Renders the library's progress callback: a rich bar on a TTY, plain lines otherwise."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self._bar: Any = None
        self._task: Any = None
        self._phase = ""
        self._last_mark = -1

    def __call__(self, phase: str, done: int, total: int) -> None:
        if phase != self._phase:
            self.close()
            self._phase, self._last_mark = phase, -1
            if self.tty:
                from rich.progress import Progress

                self._bar = Progress(transient=False, console=None)
                self._bar.start()
                self._task = self._bar.add_task(phase, total=max(total, 1))
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=max(total, 1))
            return
        if total == 0:
            return  # the count is not known yet
        # Plain lines for logs: quarters of long transfers, and every finished phase.
        quarter = (4 * done) // total
        if quarter != self._last_mark and (quarter == 4 or total >= 100):
            self._last_mark = quarter
            sys.stderr.write(f"mavmission: {phase}: {done}/{total}\n")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _cmd_upload(args: argparse.Namespace) -> int:
    from mavmission.files.missionfile import check_flyable, read_mission_file
    from mavmission.mavlink.protocol import type_name
    from mavmission.mavlink.transfers import upload_mission

    mission = read_mission_file(args.file)  # bad files fail before any socket opens
    check_flyable(args.file, mission)
    key, timing = _link_setup(args)
    view = _ProgressView()
    try:
        with _connect(args, key) as conn:
            if conn.firmware != mission.firmware:
                # Re-read for the vehicle's flavour: home at seq 0 on ArduPilot only.
                mission = read_mission_file(args.file, firmware=conn.firmware)
            report = upload_mission(
                conn, mission, verify=not args.no_verify, timing=timing, progress=view
            )
    finally:
        view.close()
    lists = ", ".join(f"{r.count} {type_name(r.mission_type)}" for r in report.lists)
    check = "verified by read-back" if all(r.verified for r in report.lists) else "not verified"
    print(
        f"uploaded {lists} items to system {report.target_system} ({report.firmware}) on "
        f"{report.url}: {check} ({report.seconds:.2f} s)"
    )
    _print_upload_notes(report, "")
    return EXIT_OK


def _print_upload_notes(report: Any, indent: str) -> None:
    """What an upload report says beyond its headline: lost final ACKs that the read-back
    settled, the vehicle's dropped values, and its STATUSTEXT."""
    from mavmission.mavlink.protocol import type_name

    for r in report.lists:
        if r.ack_lost:
            print(
                f"{indent}note: the final MISSION_ACK for the {type_name(r.mission_type)} list "
                "was lost; the read-back matched, so the upload is complete"
            )
    for note in report.warnings:
        print(f"{indent}warning: {note}")
    for text in report.statustext:
        print(f"{indent}vehicle: {text}")


def _cmd_download(args: argparse.Namespace) -> int:
    from mavmission.errors import MissionFileError, ProtocolError
    from mavmission.files.missionfile import file_kind, lost_in, render_checked, write_output
    from mavmission.mavlink.transfers import download_mission

    file_kind(args.output, writing=True)  # an unknown suffix fails before any socket opens
    key, timing = _link_setup(args)
    view = _ProgressView()
    try:
        with _connect(args, key) as conn:
            mission = download_mission(conn, timing=timing, progress=view)
    finally:
        view.close()
    try:
        text = render_checked(args.output, mission)
    except (ValueError, MissionFileError) as exc:
        raise ProtocolError(
            f"download: what the vehicle sent cannot be saved as {args.output}: {exc}; "
            "nothing was written"
        ) from None
    write_output(args.output, text)
    for note in (*mission.warnings, *lost_in(args.output, mission)):
        print(f"note: {note}")
    print(
        f"downloaded {len(mission.items)} mission, {len(mission.fence)} fence, "
        f"{len(mission.rally)} rally items ({mission.firmware}) to {args.output}"
    )
    return EXIT_OK


def _cmd_clear(args: argparse.Namespace) -> int:
    from mavmission.mavlink.transfers import clear_mission

    key, timing = _link_setup(args)
    with _connect(args, key) as conn:
        clear_mission(conn, timing=timing)
    print(f"cleared mission, fence and rally on system {conn.target_system} ({args.url})")
    return EXIT_OK


def _add_fake_autopilot(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "fake-autopilot",
        help="run a loopback fake autopilot (PX4 or ArduPilot mission protocol) for tests",
        description=(
            "Run a fake autopilot on 127.0.0.1 that speaks the vehicle side of the MAVLink "
            "mission protocol (mission, fence, rally), with seeded fault injection. Prints "
            "one 'listening on ...' line when ready. See docs/fake-autopilot.md."
        ),
    )
    p.add_argument(
        "url",
        metavar="URL",
        help="udpin:127.0.0.1:PORT (listen; 0 = free port), udpout:127.0.0.1:PORT (send "
        "first, like PX4 SITL) or tcpin:127.0.0.1:PORT",
    )
    p.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    p.add_argument("--sysid", type=int, default=1, metavar="N", help="system id (default 1)")
    p.add_argument(
        "--capacity",
        type=int,
        metavar="N",
        help="mission items the vehicle can hold (default PX4 65534, ArduPilot 650 incl. home)",
    )
    p.add_argument("--fence-capacity", type=int, default=64, metavar="N")
    p.add_argument("--rally-capacity", type=int, default=32, metavar="N")
    faults = p.add_argument_group("fault injection (both directions, seeded)")
    faults.add_argument("--loss", type=float, default=0.0, metavar="P", help="drop probability")
    faults.add_argument("--dup", type=float, default=0.0, metavar="P", help="duplicate prob.")
    faults.add_argument("--reorder", type=float, default=0.0, metavar="P", help="reorder prob.")
    faults.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="fixed delay")
    faults.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing: 64 hex digits or a passphrase (SHA-256, like MAVProxy); "
        "unsigned packets are dropped",
    )
    p.add_argument("--store", metavar="FILE.json", help="save what the vehicle holds (atomic)")
    p.add_argument("--timeout", type=float, metavar="S", help="stop by itself after S seconds")
    hooks = p.add_argument_group("test hooks")
    hooks.add_argument(
        "--silent-after", type=int, metavar="K", help="stop answering after storing item K"
    )
    hooks.add_argument(
        "--nack", metavar="RESULT", help="answer MISSION_COUNT with this MAV_MISSION_RESULT"
    )
    hooks.add_argument(
        "--nack-seq", type=int, metavar="K", help="with --nack: NACK item K instead of COUNT"
    )
    hooks.add_argument(
        "--early-ack", action="store_true", help="ACK ACCEPTED after half of the items"
    )
    hooks.add_argument(
        "--unsupported-command",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="refuse items with MAV_CMD N (MAV_MISSION_UNSUPPORTED); repeatable",
    )
    hooks.add_argument(
        "--duplicates",
        choices=["rerequest", "nack", "ignore", "ignore-refresh"],
        help="answer to a duplicate item: re-request at once (PX4 default), INVALID_SEQUENCE "
        "(ArduPilot default), ignore (current PX4), ignore and restart the re-request timer "
        "(MAVSDK's mission_raw_server)",
    )
    hooks.add_argument(
        "--abandon-download",
        type=int,
        metavar="N",
        help="serve downloads like MAVSDK's mission_raw_server: in order only, abandoned "
        "after N repeated requests or N re-request intervals of silence, then ignored until "
        "the next MISSION_REQUEST_LIST",
    )
    hooks.add_argument(
        "--boot-s",
        type=float,
        default=0.0,
        metavar="S",
        help="start-up as ArduPilot's: for S seconds from the first ground-station message "
        "refuse MISSION_COUNT (NO_SPACE, 'Only 0 items are supported'), then ignore it "
        "(ArduCopter SITL: about 2.7; default 0)",
    )
    hooks.add_argument("--retry-interval", type=float, metavar="S", help="re-request interval")
    hooks.add_argument("--max-retries", type=int, metavar="N", help="re-requests before giving up")
    p.set_defaults(handler=_cmd_fake_autopilot)


def _cmd_fake_autopilot(args: argparse.Namespace) -> int:
    import logging
    import signal

    # The fake logs a message its vehicle could not handle (and dropped) to stderr.
    logging.basicConfig(format="fake-autopilot: %(message)s", level=logging.WARNING)

    from mavmission.errors import InputError
    from mavmission.mavlink.fake import FakeAutopilot, load_signing_key, parse_fake_url
    from mavmission.mavlink.vehicle import mission_result_code

    parse_fake_url(args.url)
    for name in ("loss", "dup", "reorder"):
        value = getattr(args, name)
        if not 0.0 <= value <= 1.0:
            raise InputError(f"--{name}: must be a probability in 0..1 (got {value})")
    checks = [
        ("--sysid", args.sysid, 1, 255),
        ("--capacity", args.capacity, 0, 65535),
        ("--fence-capacity", args.fence_capacity, 0, 65535),
        ("--rally-capacity", args.rally_capacity, 0, 65535),
        ("--abandon-download", args.abandon_download, 1, 1000),
    ]
    for flag, value, low, high in checks:
        if value is not None and not low <= value <= high:
            raise InputError(f"{flag}: must be {low}..{high} (got {value})")
    if args.boot_s < 0:
        raise InputError(f"--boot-s: must be >= 0 seconds (got {args.boot_s})")
    if args.delay_ms < 0:
        raise InputError(f"--delay-ms: must be >= 0 (got {args.delay_ms})")
    if args.timeout is not None and args.timeout <= 0:
        raise InputError(f"--timeout: must be > 0 seconds (got {args.timeout})")
    nack = None
    if args.nack is not None:
        try:
            nack = mission_result_code(args.nack)
        except ValueError as exc:
            raise InputError(f"--nack: {exc}") from None
    elif args.nack_seq is not None:
        raise InputError("--nack-seq: needs --nack RESULT")
    key = load_signing_key(args.signing_key) if args.signing_key else None
    fake = FakeAutopilot(
        flavour=args.flavour,
        sysid=args.sysid,
        capacity=args.capacity,
        fence_capacity=args.fence_capacity,
        rally_capacity=args.rally_capacity,
        loss=args.loss,
        dup=args.dup,
        reorder=args.reorder,
        delay_ms=args.delay_ms,
        seed=args.seed,
        signing_key=key,
        store=args.store,
        timeout_s=args.timeout,
        silent_after=args.silent_after,
        nack=nack,
        nack_seq=args.nack_seq,
        early_ack=args.early_ack,
        unsupported_commands=args.unsupported_command,
        retry_interval_s=args.retry_interval,
        max_retries=args.max_retries,
        duplicates=args.duplicates,
        abandon_download=args.abandon_download,
        boot_s=args.boot_s,
    )
    try:
        where = fake.start(args.url)
    except OSError as exc:
        raise InputError(f"fake-autopilot {args.url}: cannot open socket: {exc}") from None
    previous = signal.signal(signal.SIGTERM, lambda *_: fake.request_stop())
    try:
        print(f"listening on {where} (client: {fake.url_for_client})", flush=True)
        while not fake.wait(0.5):
            pass
    finally:
        fake.stop()
        signal.signal(signal.SIGTERM, previous)
    if fake.error is not None:
        raise fake.error
    return EXIT_OK


# --------------------------------------------------------------------------- pipeline


def _add_plan(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a path, build the mission, write files and optionally upload it",
        description=(
            "The main job: validate MAP, plan a path minimising length + turn_cost x turns, "
            "build the mission for the map's firmware, write the requested files atomically, "
            "and with --upload push mission and fence to the vehicle and verify by read-back. "
            "Exit 0 on success, 2 on bad input, 3 when there is no path, 4 on link failure."
        ),
    )
    p.add_argument(
        "map",
        metavar="MAP.yaml",
        nargs="?",
        help="obstacle map (leave it out and give --start, --goal and --altitude instead)",
    )
    p.add_argument(
        "--obstacles",
        action="append",
        default=[],
        metavar="FILE",
        help="add the obstacles (and inclusion zones) of a GeoJSON, KML or QGroundControl "
        ".plan file; repeatable",
    )
    p.add_argument(
        "--corridor-radius",
        type=_pos_float,
        default=None,
        metavar="M",
        help="half-width of imported lines that carry no radius of their own",
    )
    p.add_argument(
        "--start",
        type=_lat_lon,
        metavar="LAT,LON",
        help="without a map: the start, also the origin (LAT,LON,ALT gives its altitude AMSL)",
    )
    p.add_argument("--goal", type=_lat_lon, metavar="LAT,LON", help="without a map: the goal")
    p.add_argument(
        "--altitude",
        type=_pos_float,
        metavar="M",
        help="without a map: flight altitude above the start, metres",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument(
        "--algorithm", choices=("optimal", "seed"), default=None, help="override the map's"
    )
    p.add_argument(
        "--turn-cost", type=_nonneg_float, default=None, metavar="X", help="cost of one turn"
    )
    p.add_argument(
        "--time-limit", type=_pos_float, default=None, metavar="S", help="budget in seconds"
    )
    p.add_argument("--plot", metavar="FILE", default=None, help="draw the plan (.png or .svg)")
    p.add_argument("-o", "--output", metavar="FILE.plan", help="write a QGroundControl .plan")
    p.add_argument("--wpl", metavar="FILE", help="write a QGC WPL 110 file (.waypoints)")
    p.add_argument("--geojson", metavar="FILE", help="write path, waypoints and obstacles")
    p.add_argument(
        "--fence",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="geofence from the obstacles and bounds (default: on); with --no-fence a fence "
        "already on the vehicle stays: `mavmission clear URL` removes it",
    )
    p.add_argument(
        "--fence-simplify",
        action="store_true",
        help="merge overlapping polygon fences and cut their vertices to fit the vehicle's "
        "fence storage; every simplified zone still covers its obstacles and stays inside "
        "their inflated outline",
    )
    p.add_argument(
        "--altitude-frame",
        choices=("relative", "amsl"),
        default=None,
        help="altitude reference of the items (default: the map's, relative to home)",
    )
    p.add_argument("--upload", metavar="URL", help="upload to the vehicle at URL and verify")
    p.add_argument(
        "--dry-run", action="store_true", help="do everything except talking to the vehicle"
    )
    p.add_argument("--no-verify", action="store_true", help="skip the read-back check")
    _add_link_options(p)
    p.set_defaults(handler=_cmd_plan)


def _job_options(args: argparse.Namespace) -> Any:
    from mavmission.errors import InputError
    from mavmission.pipeline import JobOptions

    if args.plot is not None and not str(args.plot).lower().endswith((".png", ".svg")):
        raise InputError(f"--plot {args.plot}: expected a file name ending in .png or .svg")
    key = None
    if args.upload is not None:
        key, _ = _link_setup(argparse.Namespace(**{**vars(args), "url": args.upload}))
    return JobOptions(
        algorithm=args.algorithm,
        turn_cost=args.turn_cost,
        time_limit=args.time_limit,
        fence=args.fence,
        fence_simplify=args.fence_simplify,
        altitude_frame=args.altitude_frame,
        plan_file=args.output,
        wpl_file=args.wpl,
        geojson_file=args.geojson,
        plot_file=args.plot,
        upload_url=args.upload,
        dry_run=args.dry_run,
        verify=not args.no_verify,
        signing_key=key,
        timeout_s=args.timeout,
        target_system=args.target_system,
        target_component=args.target_component,
    )


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    from mavmission.errors import NoPathError
    from mavmission.pipeline import run_job

    options = _job_options(args)
    spec = _plan_map(args)
    view = _ProgressView()
    try:
        report = run_job(spec, options, progress=view)
    except NoPathError as exc:
        if args.json:
            print(json.dumps(exc.details or {"error": "no_path", "reason": exc.reason}))
            return EXIT_NO_PATH
        raise
    finally:
        view.close()
    if args.json:
        print(json.dumps(report.to_json(), allow_nan=False))
    else:
        _print_job(spec.source, report, dry_run=args.dry_run and args.upload is not None)
    _print_notes(spec.notes)
    for note in (*report.mission.warnings, *report.warnings):
        sys.stderr.write(f"mavmission: warning: {note}\n")
    return EXIT_OK


def _plan_map(args: argparse.Namespace) -> Any:
    """The map to plan: MAP.yaml, or one made from --start/--goal/--altitude; plus every
    --obstacles file."""
    from mavmission.errors import InputError
    from mavmission.world.mapfile import load_map

    points = {"--start": args.start, "--goal": args.goal, "--altitude": args.altitude}
    if args.map is not None:
        given = [k for k, v in points.items() if v is not None]
        if given:
            raise InputError(
                f"{' and '.join(given)}: only without a map file (the map gives start, goal "
                f"and altitude); drop {args.map} or {' and '.join(given)}"
            )
        spec = load_map(args.map)
        if not args.obstacles:
            return spec  # the importers (and their parsers) load only when a layer needs them
    else:
        missing = [k for k, v in points.items() if v is None]
        if missing:
            raise InputError(
                f"plan needs a map file, or --start, --goal and --altitude "
                f"(missing {', '.join(missing)})"
            )
        from mavmission.world.imports import bare_map

        spec = bare_map(args.start, args.goal, args.altitude)
    from mavmission.world.imports import load_obstacles, with_layers

    layers = [
        load_obstacles(path, spec.origin, corridor_radius=args.corridor_radius)
        for path in args.obstacles
    ]
    return with_layers(spec, layers)


def _print_job(source: str, report: Any, *, dry_run: bool) -> None:
    from mavmission.mavlink.protocol import type_name

    r = report.result
    gap = f"gap {r.gap:.3f}" if r.lower_bound > 0 else "no bound"
    turns = "turn" if r.turns == 1 else "turns"
    length = f"length {r.length:.2f}"
    if r.turn_radius:
        length = f"flown length {r.flown_length:.2f} (turn radius {r.turn_radius:g} m)"
    print(f"{source}: planned with {r.algorithm} in {r.time_s:.2f} s ({r.status.value})")
    print(
        f"  path: {len(r.waypoints)} waypoints, cost {r.cost:.2f} = {length} + "
        f"{r.turns} {turns} x {report.problem.turn_cost:g}; lower bound {r.lower_bound:.2f} "
        f"({gap})"
    )
    m = report.mission
    frame = "relative to home" if m.altitude_frame == "relative" else "AMSL"
    print(
        f"  mission: {len(m.items)} items for {m.firmware} (altitudes {frame}), "
        f"fence {len(m.fence)} items, rally {len(m.rally)}"
    )
    written = [*report.files, *([report.plot] if report.plot else [])]
    if written:
        print(f"  wrote: {', '.join(written)}")
    if report.upload is not None:
        u = report.upload
        lists = ", ".join(f"{x.count} {type_name(x.mission_type)}" for x in u.lists)
        check = "verified by read-back" if all(x.verified for x in u.lists) else "NOT verified"
        print(
            f"  uploaded: {lists} items to system {u.target_system} ({u.firmware}) on {u.url}, "
            f"{check}, {u.seconds:.2f} s"
        )
        _print_upload_notes(u, "  ")
    elif dry_run:
        print("  upload: skipped (--dry-run)")


# --------------------------------------------------------------------------- batch


def _add_batch(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "batch",
        help="plan many maps on a Dask cluster (local cores or a real cluster)",
        description=(
            "Run the main job (as `plan`, without upload) on every map given or found "
            "(*.yaml, *.yml) in a folder, on Dask: a LocalCluster of one process per core, or "
            "the cluster at --scheduler. Writes OUTDIR/<map name>/ (mission files and "
            "result.json, the `plan --json` object) and OUTDIR/summary.csv and summary.json. "
            "Exit 0 when every map got a mission, 2 if any map was bad input, else 3 if any "
            "had no path, else 1 if a map failed (its worker died twice); 4 when the "
            "scheduler cannot be reached or goes away. "
            "Needs `pip install 'mavmission[batch]'`."
        ),
    )
    p.add_argument("maps", nargs="+", metavar="MAP_OR_DIR", help="map files or folders of maps")
    p.add_argument("-o", "--out-dir", required=True, metavar="OUTDIR", help="where to write")
    p.add_argument(
        "--workers", type=int, default=None, metavar="N", help="local workers (default: cores)"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="use the Dask cluster whose scheduler is at ADDRESS (tcp://HOST:PORT) instead "
        "of a local one",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip maps whose result.json exists for the same map text and options",
    )
    p.add_argument("--json", action="store_true", help="print summary.json instead of a table")
    p.add_argument(
        "--algorithm", choices=("optimal", "seed"), default=None, help="override the maps'"
    )
    p.add_argument(
        "--turn-cost", type=_nonneg_float, default=None, metavar="X", help="cost of one turn"
    )
    p.add_argument(
        "--time-limit",
        type=_pos_float,
        default=None,
        metavar="S",
        help="planner budget per map in seconds (default: each map's planner.time_limit)",
    )
    p.add_argument(
        "--map-timeout",
        type=_pos_float,
        default=300.0,
        metavar="S",
        help="give up on a map still running S seconds after it started and restart its "
        "worker (default 300; the planner normally stops itself at its time limit)",
    )
    p.add_argument(
        "--files",
        default="plan",
        metavar="LIST",
        help="mission files per map, comma-separated from plan, wpl, geojson (default: plan)",
    )
    p.add_argument("--plot", action="store_true", help="also draw each plan to plan.png")
    p.add_argument(
        "--fence",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="geofence from the obstacles and bounds (default: on)",
    )
    p.add_argument(
        "--altitude-frame",
        choices=("relative", "amsl"),
        default=None,
        help="altitude reference of the items (default: each map's)",
    )
    p.set_defaults(handler=_cmd_batch)


class _BatchView:
    """Batch progress: a rich bar (done / failed / running, ETA) on a TTY, else tenths."""

    def __init__(self) -> None:
        self._bar: Any = None
        self._task: Any = None
        self._last_tenth = -1
        if sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("batch"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[counts]}"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self._bar.start()
            self._task = self._bar.add_task("batch", total=None, counts="")

    def __call__(self, progress: Any) -> None:
        counts = f"failed {progress.failed}, running {progress.running}"
        total = max(progress.total, 1)
        if self._bar is not None:
            self._bar.update(self._task, completed=progress.done, total=total, counts=counts)
            return
        tenth = (10 * progress.done) // total
        if tenth != self._last_tenth and progress.done:
            self._last_tenth = tenth
            sys.stderr.write(
                f"mavmission: batch: {progress.done}/{progress.total} done, {counts}\n"
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _cmd_batch(args: argparse.Namespace) -> int:
    import json

    from mavmission.batch.engine import BatchOptions
    from mavmission.batch.job import run_batch

    options = BatchOptions(
        algorithm=args.algorithm,
        turn_cost=args.turn_cost,
        time_limit=args.time_limit,
        fence=args.fence,
        altitude_frame=args.altitude_frame,
        files=tuple(f.strip() for f in args.files.split(",") if f.strip()),
        plot=args.plot,
    )
    view = _BatchView()
    try:
        report = run_batch(
            args.maps,
            args.out_dir,
            options,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            map_timeout=args.map_timeout,
            on_progress=view,
        )
    finally:
        view.close()
    if args.json:
        print(json.dumps(report.summary, allow_nan=False))
    else:
        _print_batch(report.summary, report.rows, report.written)
    return report.exit_code


def _print_batch(doc: dict[str, Any], rows: list[Any], written: list[str]) -> None:
    from mavmission.cli.tables import print_batch

    print_batch(rows)
    c = doc["counts"]
    resumed = f", {doc['resumed']} resumed" if doc["resumed"] else ""
    print(
        f"batch: {doc['maps']} maps: {c['ok']} ok, {c['timeout']} timeout, "
        f"{c['no_path']} no path, {c['bad_input']} bad input, {c['failed']} failed{resumed}; "
        f"{doc['wall_s']:.1f} s on {doc['workers']} workers ({doc['cluster']})"
    )
    print(f"wrote: {', '.join(written)}")


def _add_demo(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "demo",
        help="plan the demo map, upload it to the bundled fake autopilot and read it back",
        description=(
            "The embedded default: start the bundled fake autopilot on a free loopback port, "
            "run the main job on missions/demo.yaml (plan, write .plan, .waypoints, .geojson "
            "and a plot, upload and verify), download the mission back, print it, stop the fake."
        ),
    )
    p.add_argument("--map", metavar="MAP.yaml", help="map to use (default: missions/demo.yaml)")
    p.add_argument(
        "--out-dir", default="out/demo", metavar="DIR", help="where to write (default out/demo)"
    )
    p.add_argument(
        "--loss", type=float, default=0.0, metavar="P", help="packet loss on the fake's link"
    )
    p.set_defaults(handler=_cmd_demo)


def _demo_map(explicit: str | None) -> str:
    from pathlib import Path

    from mavmission.errors import InputError

    if explicit is not None:
        return explicit
    here = Path(__file__).resolve().parents[2] / "missions" / "demo.yaml"
    for candidate in (Path("missions") / "demo.yaml", here):
        if candidate.is_file():
            return str(candidate)
    raise InputError("demo: missions/demo.yaml not found; run from the project or pass --map")


def _cmd_demo(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mavmission.cli.tables import print_mission
    from mavmission.errors import InputError
    from mavmission.mavlink.connection import connect
    from mavmission.mavlink.fake import spawn_fake_autopilot
    from mavmission.mavlink.transfers import download_mission
    from mavmission.pipeline import JobOptions, run_job
    from mavmission.world.mapfile import load_map

    if not 0.0 <= args.loss < 1.0:
        raise InputError(f"--loss must be in [0, 1) (got {args.loss})")
    source = _demo_map(args.map)
    spec = load_map(source)
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out-dir {out}: cannot create: {exc.strerror}") from None
    fake_args = ["--flavour", spec.vehicle.firmware, "--seed", "1"]
    if args.loss:
        fake_args += ["--loss", str(args.loss)]
    print(f"starting the bundled fake autopilot ({spec.vehicle.firmware}) on loopback ...")
    with spawn_fake_autopilot("udpin:127.0.0.1:0", *fake_args, timeout_s=120.0) as fake:
        url = fake.url_for_client
        print(f"fake autopilot listening on {fake.url}; ground station uses {url}")
        options = JobOptions(
            plan_file=str(out / "mission.plan"),
            wpl_file=str(out / "mission.waypoints"),
            geojson_file=str(out / "mission.geojson"),
            plot_file=str(out / "plan.png"),
            upload_url=url,
        )
        view = _ProgressView()
        try:
            report = run_job(spec, options, progress=view)
        finally:
            view.close()
        _print_job(source, report, dry_run=False)
        print(f"plot of the path: {report.plot}")
        with connect(url) as conn:
            back = download_mission(conn)
        print(f"read back from the fake autopilot on {url}:")
        print_mission(back, title=f"vehicle on {url}")
    print("fake autopilot stopped; demo complete")
    return EXIT_OK


# --------------------------------------------------------------------------- routes


def _add_route_inputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", metavar="MISSION", help="mission file (.plan, .waypoints)")
    p.add_argument(
        "--obstacles",
        required=True,
        nargs="+",
        action="extend",
        metavar="FILE",
        help="obstacle map (.yaml: its obstacles, origin and clearance = vehicle radius + "
        "safety margin) and/or obstacle files (GeoJSON, KML, QGroundControl .plan geofence; "
        "without a map, around the mission's home with clearance 0)",
    )
    p.add_argument(
        "--corridor-radius",
        type=_pos_float,
        default=None,
        metavar="M",
        help="half-width of lines (power lines, fences) that carry no radius of their own",
    )
    p.add_argument(
        "--margin",
        type=_nonneg_float,
        default=None,
        metavar="M",
        help="clearance in metres every leg keeps from every obstacle (default: the map's "
        "vehicle radius + safety margin; 0 without a map)",
    )
    p.add_argument(
        "--firmware",
        choices=("px4", "ardupilot"),
        help="how to read the file (default: the .plan's firmwareType; ardupilot for WPL)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")


def _add_check(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "check",
        help="check every leg of an existing mission against obstacles",
        description=(
            "Read a .plan or .waypoints mission and check every leg between consecutive "
            "position items (takeoff, waypoints, loiters, land, spline waypoints, and RTL's "
            "line home) against the obstacles' footprints at the leg's altitude, with the "
            "independent checker. Also reports waypoints inside an obstacle and loiter "
            "circles that cut one. Items without a position and the legs a DO_JUMP implies "
            "are skipped. Exit 0 when everything is clear, 3 when anything crosses, 2 on bad "
            "input."
        ),
    )
    _add_route_inputs(p)
    p.set_defaults(handler=_cmd_check)


def _route_inputs(args: argparse.Namespace) -> tuple[Any, Any]:
    from mavmission.files.missionfile import read_mission_file
    from mavmission.routes.obstacles import read_obstacles

    mission = read_mission_file(args.mission, firmware=args.firmware)
    world = read_obstacles(
        args.obstacles, mission, margin=args.margin, corridor_radius=args.corridor_radius
    )
    return mission, world


def _cmd_check(args: argparse.Namespace) -> int:
    import json

    from rich.console import Console

    from mavmission.cli.tables import check_table
    from mavmission.routes.check import check_mission

    mission, world = _route_inputs(args)
    check = check_mission(mission, world)
    status = EXIT_OK if check.ok else EXIT_NO_PATH
    if args.json:
        out = check.to_json()
        out["mission"] = args.mission
        print(json.dumps(out, allow_nan=False))
        return status
    console = Console() if sys.stdout.isatty() else Console(width=160)
    verdict = (
        "all clear"
        if check.ok
        else f"{len(check.crossing)} leg(s) cross, {len(check.findings)} other finding(s)"
    )
    console.print(
        f"{args.mission}: {len(check.legs)} legs checked against "
        f"{check.to_json()['obstacle_count']} obstacles from {', '.join(world.sources)} "
        f"(clearance {world.clearance:g} m): {verdict}",
        highlight=False,
        soft_wrap=True,
    )
    console.print(check_table(check))
    for finding in check.findings:
        console.print(f"  {finding.message}", highlight=False, soft_wrap=True)
    for note in check.notes:
        sys.stderr.write(f"mavmission: note: {note}\n")
    if not check.ok:
        console.print(
            f"  reroute it: mavmission reroute {args.mission} --obstacles "
            f"{' '.join(world.sources)} -o OUT",
            highlight=False,
            soft_wrap=True,
        )
    return status


def _add_reroute(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "reroute",
        help="insert detour waypoints where an existing mission's legs cross obstacles",
        description=(
            "Keep every item of MISSION, in order, and where a leg crosses an obstacle insert "
            "the cheapest detour waypoints (altitudes interpolated along the leg in its "
            "altitude frame, the destination's acceptance radius); DO_JUMP targets are "
            "renumbered, home, fence and rally points kept. The result passes `mavmission "
            "check` and is written atomically to OUT. A waypoint inside an obstacle, or a "
            "leg that cannot be rerouted, is exit 3 naming the item's seq, and nothing is "
            "written."
        ),
    )
    _add_route_inputs(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT", help=".plan or .waypoints")
    p.add_argument(
        "--fence",
        action="store_true",
        help="add the obstacles to the geofence (exclusion circles; not those the mission "
        "flies over)",
    )
    p.add_argument(
        "--algorithm", choices=("optimal", "seed"), default=None, help="override the map's"
    )
    p.add_argument(
        "--turn-cost", type=_nonneg_float, default=None, metavar="X", help="cost of one turn"
    )
    p.add_argument(
        "--time-limit", type=_pos_float, default=None, metavar="S", help="budget per leg, s"
    )
    p.add_argument(
        "--plot", metavar="FILE", help="draw the mission before (dashed) and after (.png/.svg)"
    )
    p.add_argument("--upload", metavar="URL", help="upload the rerouted mission and verify it")
    p.add_argument("--no-verify", action="store_true", help="skip the read-back check")
    _add_link_options(p)
    p.set_defaults(handler=_cmd_reroute)


def _cmd_reroute(args: argparse.Namespace) -> int:
    import json

    from rich.console import Console

    from mavmission.cli.tables import reroute_table
    from mavmission.errors import InputError, NoPathError
    from mavmission.files.missionfile import file_kind, lost_in, render_mission, write_output
    from mavmission.pipeline import check_writable
    from mavmission.routes.reroute import reroute_mission

    file_kind(args.output)
    check_writable(args.output)
    if args.plot is not None:
        if not str(args.plot).lower().endswith((".png", ".svg")):
            raise InputError(f"--plot {args.plot}: expected a file name ending in .png or .svg")
        check_writable(args.plot)
    key = timing = None
    if args.upload is not None:
        key, timing = _link_setup(argparse.Namespace(**{**vars(args), "url": args.upload}))
    mission, world = _route_inputs(args)
    try:
        result = reroute_mission(
            mission,
            world,
            algorithm=args.algorithm or world.spec.planner.algorithm,
            fence=args.fence,
            turn_cost=args.turn_cost,
            time_limit=args.time_limit,
        )
    except NoPathError as exc:
        if args.json:
            print(json.dumps({"error": "no_path", "reason": exc.reason}))
            return EXIT_NO_PATH
        raise
    text = render_mission(args.output, result.mission)
    if args.plot is not None:
        from mavmission.routes.picture import plot_reroute

        plot_reroute(result, args.plot)
    write_output(args.output, text)
    upload = None
    if args.upload is not None:
        upload = _upload_rerouted(args, result.mission, key, timing)
    if args.json:
        out = result.to_json()
        out.update({"mission": args.mission, "output": args.output, "plot": args.plot})
        out["upload"] = None if upload is None else {"url": upload.url, "items": upload.items}
        print(json.dumps(out, allow_nan=False))
    else:
        console = Console() if sys.stdout.isatty() else Console(width=160)
        n = len(result.changed)
        console.print(
            f"{args.mission}: {n} of {len(result.before.legs)} legs crossed obstacles and were "
            f"rerouted (+{sum(c.added for c in result.changed)} waypoints, +"
            f"{result.extra_length:.1f} m, extra cost {result.extra_cost:.1f}) in "
            f"{result.time_s:.2f} s; wrote {args.output} ({len(result.mission.items)} items, "
            "every leg clear)",
            highlight=False,
            soft_wrap=True,
        )
        if n:
            console.print(reroute_table(result))
        if args.plot is not None:
            console.print(f"  plot: {args.plot}", highlight=False, soft_wrap=True)
        if upload is not None:
            console.print(
                f"  uploaded {upload.items} items to system {upload.target_system} "
                f"({upload.firmware}) on {upload.url}",
                highlight=False,
                soft_wrap=True,
            )
    for note in (*result.before.notes, *result.warnings, *lost_in(args.output, result.mission)):
        sys.stderr.write(f"mavmission: note: {note}\n")
    return EXIT_OK


def _upload_rerouted(args: argparse.Namespace, mission: Any, key: Any, timing: Any) -> Any:
    from mavmission.errors import InputError
    from mavmission.mavlink.transfers import upload_mission
    from mavmission.mission.build import retarget

    view = _ProgressView()
    try:
        with _connect(argparse.Namespace(**{**vars(args), "url": args.upload}), key) as conn:
            to_send = mission
            if conn.firmware != mission.firmware:
                try:
                    to_send = retarget(mission, conn.firmware)
                except ValueError as exc:
                    raise InputError(f"--upload {args.upload}: {exc}") from None
            return upload_mission(
                conn, to_send, verify=not args.no_verify, timing=timing, progress=view
            )
    finally:
        view.close()


# --------------------------------------------------------------------------- main

_COMMANDS: list[Callable[[argparse._SubParsersAction[_Parser]], None]] = [
    _add_validate,
    _add_plan,
    _add_convert,
    _add_show,
    _add_check,
    _add_reroute,
    _add_upload,
    _add_download,
    _add_clear,
    _add_fake_autopilot,
    _add_batch,
    _add_demo,
]


def build_parser() -> _Parser:
    parser = _Parser(
        prog="mavmission",
        description="Plan collision-free MAVLink missions from an obstacle map and upload them.",
    )
    parser.add_argument("--version", action="version", version=f"mavmission {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show Python tracebacks for every error"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in _COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except MavmissionError as exc:
        if args.debug:
            raise
        err(str(exc))
        return exc.exit_code
    except KeyboardInterrupt:
        err("interrupted")
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # a bug: one line for the pilot, the traceback with --debug
        if args.debug:
            raise
        what = str(exc).splitlines()[0][:200] if str(exc) else ""
        detail = f"{type(exc).__name__}: {what}" if what else type(exc).__name__
        err(
            f"internal error in '{args.command}' ({detail}); this is a bug in mavmission. "
            "Run with --debug for details."
        )
        return EXIT_INTERNAL
