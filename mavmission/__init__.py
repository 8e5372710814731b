"""mavmission: from a preloaded obstacle map to a verified MAVLink mission.

Units everywhere: metres in a local east/north/up frame around the map origin, degrees for
latitude and longitude, seconds for time.
"""

from mavmission.errors import (
    ConnectionStringError,
    HeartbeatTimeout,
    InputError,
    LinkError,
    MapError,
    MavmissionError,
    MissionFileError,
    MissionRejected,
    NoPathError,
    ProtocolError,
    TransferTimeout,
    VerificationError,
)
from mavmission.world.mapfile import MapSpec, load_map, parse_map

__version__ = "0.1.0"

__all__ = [
    "ConnectionStringError",
    "HeartbeatTimeout",
    "InputError",
    "LinkError",
    "MapError",
    "MapSpec",
    "MavmissionError",
    "MissionFileError",
    "MissionRejected",
    "NoPathError",
    "ProtocolError",
    "TransferTimeout",
    "VerificationError",
    "__version__",
    "load_map",
    "parse_map",
]
