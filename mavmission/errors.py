"""Every error mavmission raises on purpose, with the exit code the CLI gives it.

The tree::

    MavmissionError                 exit 1 unless a subclass says otherwise
    ├── InputError                  exit 2: bad map, mission file, option or URL
    │   ├── MapError                an obstacle map failed validation
    │   ├── MissionFileError        a .plan / .waypoints / JSON file is malformed
    │   └── ConnectionStringError   a link URL we cannot parse
    ├── NoPathError                 exit 3: the planner proved or gave up finding a path
    ├── ClusterError                exit 4: the Dask scheduler of a batch went away
    └── LinkError                   exit 4: the vehicle did not take the mission
        ├── HeartbeatTimeout        nothing (or nothing usable) heard on the link
        ├── TransferTimeout         the vehicle went silent mid-transfer
        ├── MissionRejected         the vehicle NACKed (MAV_MISSION_RESULT in words)
        ├── ProtocolError           the vehicle broke the protocol (e.g. an early ACK)
        └── VerificationError       read-back differs from what we sent

The CLI catches only ``MavmissionError`` and prints its message; anything else is a bug
and gets a traceback (exit 1).
"""

from __future__ import annotations

from typing import Any


class MavmissionError(Exception):
    """Root of all deliberate mavmission errors."""

    exit_code = 1


class InputError(MavmissionError):
    """Something the user gave us is wrong; the message says what and where."""

    exit_code = 2


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class MapError(InputError):
    """An obstacle map is invalid.

    The message names the file, the field path (``obstacles[3].radius``), the value found and
    what was expected, so a pilot can fix the file without reading code.
    """

    def __init__(
        self,
        source: str,
        field: str,
        problem: str,
        *,
        value: Any = None,
        has_value: bool = False,
        line: int | None = None,
    ) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        self.value = value
        self.line = line
        where = source if line is None else f"{source}:{line}"
        location = f"{where}: {field}" if field else where
        shown = f" (got {_show(value)})" if has_value else ""
        super().__init__(f"{location}: {problem}{shown}")


class MissionFileError(InputError):
    """A mission file (.plan, QGC WPL 110, JSON store) cannot be read."""


class ConnectionStringError(InputError):
    """A MAVLink connection URL is malformed."""


class NoPathError(MavmissionError):
    """No collision-free path was found; ``reason`` says why (proof or budget)."""

    exit_code = 3

    def __init__(self, reason: str, details: dict[str, Any] | None = None) -> None:
        self.reason = reason
        #: The planner's full answer (``PlanResult.to_json()``) for ``--json`` output.
        self.details = details or {}
        super().__init__(f"no path: {reason}")


class ClusterError(MavmissionError):
    """The batch lost (or never reached) its Dask scheduler: a link failure, exit 4."""

    exit_code = 4


class LinkError(MavmissionError):
    """The link to the vehicle failed or the vehicle refused the mission."""

    exit_code = 4


class HeartbeatTimeout(LinkError):
    """No autopilot heartbeat arrived in time."""


class TransferTimeout(LinkError):
    """The vehicle stopped answering during a mission transfer."""


class MissionRejected(LinkError):
    """The vehicle answered with a MISSION_ACK other than ACCEPTED."""

    def __init__(self, result: str, message: str) -> None:
        self.result = result
        super().__init__(message)


class ProtocolError(LinkError):
    """The vehicle broke the protocol in a way we cannot recover from (e.g. an early ACK)."""


class VerificationError(LinkError):
    """The mission read back from the vehicle differs from the one uploaded."""
