"""Command-line interface: the only place that prints, and where errors become exit codes.

Exit codes: 0 success; 1 internal error; 2 bad input (map, file, option); 3 no path;
4 link failure (no heartbeat, timeout, NACK, verification mismatch).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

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
        help="check obstacle maps and print a one-line summary of each",
        description="Validate obstacle maps (YAML v1). Exit 0 when all are valid, 2 otherwise.",
    )
    p.add_argument("maps", nargs="+", metavar="MAP.yaml", help="map files to check")
    p.set_defaults(handler=_cmd_validate)


def _cmd_validate(args: argparse.Namespace) -> int:
    from mavmission.mapfile import load_map

    status = EXIT_OK
    for path in args.maps:
        try:
            spec = load_map(path)
        except MavmissionError as exc:
            err(str(exc))
            status = EXIT_INPUT
            continue
        print(
            f"{path}: ok: {spec.dim}D, {len(spec.obstacles)} obstacles, "
            f"start-goal distance {spec.start_goal_distance():.1f} m, "
            f"firmware {spec.vehicle.firmware}"
        )
    return status


# --------------------------------------------------------------------------- planner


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
    from mavmission.atomic import write_text_atomic
    from mavmission.missionfile import lost_in, read_mission_file, render_mission

    mission = read_mission_file(args.input, firmware=args.firmware)
    text = render_mission(args.output, mission)
    for note in lost_in(args.output, mission):
        sys.stderr.write(f"mavmission: warning: {note}; use a .plan file to keep it\n")
    write_text_atomic(args.output, text)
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
    from mavmission.missionfile import read_mission_file
    from mavmission.showtable import print_mission

    mission = read_mission_file(args.file, firmware=args.firmware)
    print_mission(mission, title=args.file)
    return EXIT_OK


# --------------------------------------------------------------------------- link


# --------------------------------------------------------------------------- pipeline


# --------------------------------------------------------------------------- main

_COMMANDS: list[Callable[[argparse._SubParsersAction[_Parser]], None]] = [
    _add_validate,
    _add_convert,
    _add_show,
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
