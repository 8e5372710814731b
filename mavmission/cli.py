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


def _add_plan(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a collision-free path through an obstacle map",
        description=(
            "Plan a path minimising length + turn_cost x turns. Exit 0 with a path, 3 when no "
            "path exists or none was found (the reason says which), 2 on bad input."
        ),
    )
    p.add_argument("map", metavar="MAP.yaml", help="obstacle map")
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
    p.set_defaults(handler=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    from mavmission.errors import InputError, NoPathError
    from mavmission.mapfile import load_map
    from mavmission.planner import plan
    from mavmission.problem import Problem

    if args.plot is not None and not str(args.plot).lower().endswith((".png", ".svg")):
        raise InputError(f"--plot {args.plot}: expected a file name ending in .png or .svg")
    spec = load_map(args.map)
    problem = Problem.from_map(spec, turn_cost=args.turn_cost, time_limit=args.time_limit)
    algorithm = args.algorithm or spec.planner.algorithm
    result = plan(problem, algorithm)
    if args.plot is not None and result.found:
        try:
            from mavmission.plot import plot_plan  # type: ignore[import-not-found,unused-ignore]
        except ImportError:
            raise InputError(
                "--plot: plotting is not available (mavmission.plot missing)"
            ) from None
        plot_plan(problem, result, args.plot, title=spec.name)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
        return EXIT_OK if result.found else EXIT_NO_PATH
    if not result.found:
        raise NoPathError(result.reason or result.status.value)
    gap = f"{result.gap:.3f}" if result.lower_bound > 0 else "unknown"
    print(
        f"{args.map}: {result.algorithm}: {len(result.waypoints)} waypoints, "
        f"{result.turns} turns, length {result.length:.2f} m, "
        f"cost {result.cost:.2f} = {result.length:.2f} + {result.turns} x {problem.turn_cost:g}"
    )
    print(
        f"  lower bound {result.lower_bound:.2f} (gap {gap}), {result.status.value} "
        f"in {result.time_s:.2f} s" + (f", plot: {args.plot}" if args.plot else "")
    )
    return EXIT_OK


# --------------------------------------------------------------------------- mission files


# --------------------------------------------------------------------------- link


# --------------------------------------------------------------------------- pipeline


# --------------------------------------------------------------------------- main

_COMMANDS: list[Callable[[argparse._SubParsersAction[_Parser]], None]] = [
    _add_validate,
    _add_plan,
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
