"""Render the CLI reference (docs/cli.md) from the argparse parser itself.

The reference is generated, not hand-kept, so it cannot drift from the parser: a test
compares ``docs/cli.md`` with :func:`reference_markdown` and ``pytest --update-golden``
rewrites it. Rendering walks the parser's actions instead of using ``format_help`` so the
text does not change with the terminal width or the Python version.
"""

from __future__ import annotations

import argparse

__all__ = ["reference_markdown"]

_INTRO = """\
# CLI reference

Generated from the argument parser (`mavmission/clidoc.py`); a test keeps this file in sync.
Every command exits 0 on success, 1 on an internal error, 2 on bad input (map, file, option,
URL), 3 when there is no path, 4 on a link failure (no heartbeat, timeout, NACK,
verification mismatch). Global options: `--version`, `--debug` (show tracebacks).

Connection URLs, as pymavlink and MAVProxy users know them: `udp:HOST:PORT` or
`udpin:HOST:PORT` (listen, e.g. for PX4 SITL on 14550), `udpout:HOST:PORT` (send first),
`tcp:HOST:PORT` (connect, e.g. ArduPilot SITL on 5760), `tcpin:HOST:PORT` (listen), and
serial `DEVICE[,BAUD]` (e.g. `/dev/ttyUSB0,57600`).
"""


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _help_of(parser: argparse.ArgumentParser, name: str) -> str:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                if choice.dest == name:
                    return choice.help or ""
    return ""


def _metavar(action: argparse.Action) -> str:
    if action.metavar is not None:
        return str(action.metavar)
    if action.choices:
        return "{" + ",".join(map(str, action.choices)) + "}"
    return action.dest.upper()


def _usage_token(action: argparse.Action) -> str:
    if not action.option_strings:
        return _metavar(action) + (" ..." if action.nargs == "+" else "")
    if isinstance(action, argparse.BooleanOptionalAction):
        return f"[{' | '.join(action.option_strings)}]"
    flag = max(action.option_strings, key=len)
    token = flag if action.nargs == 0 else f"{flag} {_metavar(action)}"
    return token if action.required else f"[{token}]"


def _row(action: argparse.Action) -> str:
    if action.option_strings:
        takes = "" if action.nargs == 0 else f" {_metavar(action)}"
        names = ", ".join(f"`{s}{takes}`" for s in action.option_strings)
        if isinstance(action, argparse.BooleanOptionalAction):
            names = ", ".join(f"`{s}`" for s in action.option_strings)
    else:
        names = f"`{_metavar(action)}`"
    text = (action.help or "").replace("|", "\\|")
    if action.required and action.option_strings:
        text += " (required)"
    return f"| {names} | {text} |"


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".")


def reference_markdown(parser: argparse.ArgumentParser) -> str:
    lines = [_INTRO]
    for name, sub in _subparsers(parser).items():
        actions = [a for a in sub._actions if not isinstance(a, argparse._HelpAction)]
        usage = " ".join(["mavmission", name, *(_usage_token(a) for a in actions)])
        lines += [f"## `mavmission {name}`", "", _sentence(_help_of(parser, name)), ""]
        if sub.description:
            lines += [sub.description, ""]
        lines += ["```", usage, "```", "", "| argument | meaning |", "|---|---|"]
        lines += [_row(a) for a in actions]
        lines.append("")
    return "\n".join(lines)
