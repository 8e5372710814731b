"""The main job: map -> path -> mission items -> files -> vehicle, each stage once, in order.

Each stage only sees its neighbour's data: the planner gets a :class:`Problem`, the mission
builder a path, the exporters and the link a :class:`Mission`. Nothing is written before the
map has validated and a path exists; every file is written atomically; the upload comes last
so a link failure never costs the files.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavmission.errors import MissionFileError, NoPathError
from mavmission.mission.items import Mission
from mavmission.planning.problem import PlanResult, Problem
from mavmission.planning.route import Leg
from mavmission.world.mapfile import MapSpec

if TYPE_CHECKING:
    from mavmission.mavlink.connection import ProgressCallback

__all__ = ["JobOptions", "JobReport", "check_writable", "run_job"]


@dataclass(frozen=True)
class JobOptions:
    """What to do with a map beyond planning; ``None`` means "the map's setting"."""

    algorithm: str | None = None
    turn_cost: float | None = None
    time_limit: float | None = None
    fence: bool = True
    #: Merge and simplify polygon fences to fit the vehicle's fence storage.
    fence_simplify: bool = False
    altitude_frame: str | None = None
    plan_file: str | None = None
    wpl_file: str | None = None
    geojson_file: str | None = None
    plot_file: str | None = None
    upload_url: str | None = None
    #: Do everything except talking to the vehicle.
    dry_run: bool = False
    verify: bool = True
    signing_key: bytes | None = None
    timeout_s: float = 10.0
    target_system: int | None = None
    target_component: int | None = None


@dataclass
class JobReport:
    """What the job did, for the human summary and ``--json``."""

    spec: MapSpec
    problem: Problem
    result: PlanResult
    mission: Mission
    files: list[str] = field(default_factory=list)
    plot: str | None = None
    upload: Any = None  # link.UploadReport when an upload happened
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: The route's legs (start -> via[0] -> ... -> goal [-> start]); one for a plain map.
    legs: tuple[Leg, ...] = ()

    def to_json(self) -> dict[str, Any]:
        out = self.result.to_json()
        out["legs"] = [leg.to_json() for leg in self.legs]
        out["map"] = self.spec.source
        out["turn_cost"] = self.problem.turn_cost
        out["mission"] = {
            "firmware": self.mission.firmware,
            "altitude_frame": self.mission.altitude_frame,
            "items": len(self.mission.items),
            "fence_items": len(self.mission.fence),
            "rally_items": len(self.mission.rally),
            "warnings": list(self.mission.warnings),
        }
        out["warnings"] = list(self.warnings)
        out["files"] = list(self.files)
        out["plot"] = self.plot
        if self.upload is not None:
            out["upload"] = {
                "url": self.upload.url,
                "target_system": self.upload.target_system,
                "firmware": self.upload.firmware,
                "items": self.upload.items,
                "verified": all(r.verified for r in self.upload.lists),
                "seconds": round(self.upload.seconds, 3),
                "statustext": list(self.upload.statustext),
                "warnings": list(self.upload.warnings),
            }
        else:
            out["upload"] = None
        out["timings_s"] = {k: round(v, 4) for k, v in self.timings.items()}
        return out


def run_job(
    spec: MapSpec, options: JobOptions, *, progress: ProgressCallback | None = None
) -> JobReport:
    """Plan, build, export and (unless ``dry_run``) upload. Raises on the first failure.

    Raises :class:`NoPathError` (exit 3) when the planner finds no path, input errors (exit 2)
    for bad options, and :class:`~mavmission.errors.LinkError` (exit 4) from the upload.
    """
    from mavmission.files.missionfile import export_files, file_kind
    from mavmission.mission.build import build_mission
    from mavmission.planning.route import plan_route

    if options.upload_url is not None:
        from mavmission.mavlink.url import parse_url

        parse_url(options.upload_url)  # a bad URL is bad input: fail before planning
    for target in (options.plan_file, options.wpl_file):
        if target is not None:
            file_kind(target, writing=True)
    for target in _outputs(options):
        check_writable(target)
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    problem = Problem.from_map(spec, turn_cost=options.turn_cost, time_limit=options.time_limit)
    route = plan_route(problem, spec.stops(), options.algorithm or spec.planner.algorithm)
    result = route.result
    timings["plan"] = time.perf_counter() - t0
    if not result.found:
        details = result.to_json()
        details["legs"] = [leg.to_json() for leg in route.legs]
        raise NoPathError(result.reason or result.status.value, details)

    t0 = time.perf_counter()
    mission = build_mission(
        spec,
        result.waypoints,
        fence=options.fence,
        altitude_frame=options.altitude_frame,
        fence_simplify=options.fence_simplify,
    )
    timings["build"] = time.perf_counter() - t0

    report = JobReport(spec, problem, result, mission, timings=timings, legs=route.legs)
    if problem.dropped:
        report.warnings.append(problem.dropped)
    report.warnings.extend(route.warnings)
    t0 = time.perf_counter()
    if options.plot_file is not None:
        from mavmission.files.plot import plot_plan

        plot_plan(
            problem,
            result,
            options.plot_file,
            title=spec.name,
            raw_radii=problem.radii - spec.inflation,
            via=spec.via,
            world=spec,
        )
        report.plot = os.fspath(options.plot_file)
    report.files = export_files(
        spec,
        result.waypoints,
        mission,
        plan=options.plan_file,
        wpl=options.wpl_file,
        geojson=options.geojson_file,
    )
    timings["files"] = time.perf_counter() - t0

    if options.upload_url is not None and not options.dry_run:
        from mavmission.mavlink.connection import connect
        from mavmission.mavlink.protocol import Timing
        from mavmission.mavlink.transfers import upload_mission

        t0 = time.perf_counter()
        with connect(
            options.upload_url,
            signing_key=options.signing_key,
            heartbeat_timeout_s=options.timeout_s,
            target_system=options.target_system,
            target_component=options.target_component,
        ) as conn:
            to_send = mission
            if conn.firmware != mission.firmware:
                # Never send one flavour's encoding to the other: on ArduPilot a PX4 list
                # would lose its takeoff as "home". Rebuild for the vehicle and say so.
                vehicle = replace(spec.vehicle, firmware=conn.firmware)
                to_send = build_mission(
                    replace(spec, vehicle=vehicle),
                    result.waypoints,
                    fence=options.fence,
                    altitude_frame=options.altitude_frame,
                    fence_simplify=options.fence_simplify,
                )
                report.warnings.append(
                    f"the map says firmware {mission.firmware} but the vehicle on "
                    f"{options.upload_url} runs {conn.firmware}: uploaded the {conn.firmware} "
                    f"encoding (files were written for {mission.firmware})"
                )
                report.mission = to_send
            report.upload = upload_mission(
                conn,
                to_send,
                verify=options.verify,
                timing=Timing(silence_s=options.timeout_s),
                progress=progress,
            )
        timings["upload"] = time.perf_counter() - t0
    return report


def _outputs(options: JobOptions) -> list[str]:
    files = (options.plot_file, options.plan_file, options.wpl_file, options.geojson_file)
    return [os.fspath(f) for f in files if f is not None]


def check_writable(target: str) -> None:
    """Fail before anything is written if an output cannot be: no half-finished job.

    Each file is written atomically, but without this check a good ``-o`` next to an
    unwritable ``--wpl`` would leave the .plan (and the plot) behind although the job failed.
    """
    path = Path(target)
    parent = path.parent
    if path.is_dir():
        problem = "is a directory"
    elif not parent.exists():
        problem = f"directory {os.fspath(parent)} does not exist"
    elif not parent.is_dir():
        problem = f"{os.fspath(parent)} is not a directory"
    elif not os.access(parent, os.W_OK | os.X_OK):
        problem = f"directory {os.fspath(parent)} is not writable"
    else:
        return
    raise MissionFileError(f"{target}: cannot write file: {problem}")
