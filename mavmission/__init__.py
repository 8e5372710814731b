"""mavmission: from a preloaded obstacle map to a verified MAVLink mission.

Units everywhere: metres in a local east/north/up frame around the map origin, degrees for
latitude and longitude, seconds for time.

The public API, in the order the data flows (``docs/api.md`` has a worked example)::

    spec = load_map("missions/demo.yaml")                # world: a validated map
    result = plan(Problem.from_map(spec))                # planning: a checked path
    mission = build_mission(spec, result.waypoints)      # mission: MISSION_ITEM_INT items
    write_mission_file("demo.plan", mission)             # files: .plan / .waypoints
    with connect("udpout:127.0.0.1:14550") as link:      # mavlink: upload, verified
        upload_mission(link, mission)

or all of it at once: ``run_job(spec, JobOptions(plan_file=..., upload_url=...))``. Beyond
one leg: ``load_obstacles`` (GeoJSON, KML, QGroundControl fences), ``plan_route`` (via
points), ``check_mission`` and ``reroute_mission`` (missions that already exist), and
``plan_many`` (many maps on Dask).

Names are imported on first use, so ``import mavmission`` stays cheap for a CLI start and a
script pays only for the stages it touches.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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

if TYPE_CHECKING:
    from mavmission.batch.engine import BatchOptions, MapOutcome, plan_many
    from mavmission.files.missionfile import read_mission_file, write_mission_file
    from mavmission.mavlink.connection import Connection, connect
    from mavmission.mavlink.fake import FakeAutopilot
    from mavmission.mavlink.transfers import (
        UploadReport,
        clear_mission,
        download_mission,
        set_current,
        upload_mission,
    )
    from mavmission.mission.build import build_mission
    from mavmission.mission.items import Mission, MissionItem
    from mavmission.pipeline import JobOptions, JobReport, run_job
    from mavmission.planning.dispatch import plan
    from mavmission.planning.problem import PlanResult, PlanStatus, Problem
    from mavmission.planning.route import Route, plan_route
    from mavmission.routes.check import MissionCheck, check_mission
    from mavmission.routes.obstacles import read_obstacles
    from mavmission.routes.reroute import Reroute, reroute_mission
    from mavmission.world.imports import ObstacleLayer, load_obstacles
    from mavmission.world.mapfile import MapSpec, load_map, parse_map

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_LAZY = {
    "MapSpec": "mavmission.world.mapfile",
    "ObstacleLayer": "mavmission.world.imports",
    "load_obstacles": "mavmission.world.imports",
    "load_map": "mavmission.world.mapfile",
    "parse_map": "mavmission.world.mapfile",
    "Problem": "mavmission.planning.problem",
    "PlanResult": "mavmission.planning.problem",
    "PlanStatus": "mavmission.planning.problem",
    "plan": "mavmission.planning.dispatch",
    "Route": "mavmission.planning.route",
    "plan_route": "mavmission.planning.route",
    "Mission": "mavmission.mission.items",
    "MissionItem": "mavmission.mission.items",
    "build_mission": "mavmission.mission.build",
    "read_mission_file": "mavmission.files.missionfile",
    "write_mission_file": "mavmission.files.missionfile",
    "Connection": "mavmission.mavlink.connection",
    "connect": "mavmission.mavlink.connection",
    "UploadReport": "mavmission.mavlink.transfers",
    "clear_mission": "mavmission.mavlink.transfers",
    "download_mission": "mavmission.mavlink.transfers",
    "set_current": "mavmission.mavlink.transfers",
    "upload_mission": "mavmission.mavlink.transfers",
    "FakeAutopilot": "mavmission.mavlink.fake",
    "JobOptions": "mavmission.pipeline",
    "JobReport": "mavmission.pipeline",
    "run_job": "mavmission.pipeline",
    "MissionCheck": "mavmission.routes.check",
    "check_mission": "mavmission.routes.check",
    "read_obstacles": "mavmission.routes.obstacles",
    "Reroute": "mavmission.routes.reroute",
    "reroute_mission": "mavmission.routes.reroute",
    "BatchOptions": "mavmission.batch.engine",
    "MapOutcome": "mavmission.batch.engine",
    "plan_many": "mavmission.batch.engine",
}

__all__ = [
    "BatchOptions",
    "Connection",
    "ConnectionStringError",
    "FakeAutopilot",
    "HeartbeatTimeout",
    "InputError",
    "JobOptions",
    "JobReport",
    "LinkError",
    "MapError",
    "MapOutcome",
    "MapSpec",
    "MavmissionError",
    "Mission",
    "MissionCheck",
    "MissionFileError",
    "MissionItem",
    "MissionRejected",
    "NoPathError",
    "ObstacleLayer",
    "PlanResult",
    "PlanStatus",
    "Problem",
    "ProtocolError",
    "Reroute",
    "Route",
    "TransferTimeout",
    "UploadReport",
    "VerificationError",
    "__version__",
    "build_mission",
    "check_mission",
    "clear_mission",
    "connect",
    "download_mission",
    "load_map",
    "load_obstacles",
    "parse_map",
    "plan",
    "plan_many",
    "plan_route",
    "read_mission_file",
    "read_obstacles",
    "reroute_mission",
    "run_job",
    "set_current",
    "upload_mission",
    "write_mission_file",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mavmission' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
