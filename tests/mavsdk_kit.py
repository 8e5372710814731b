"""MAVSDK's ``mission_raw_server`` as an independent vehicle on a free loopback UDP port."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from mavmission.mission.items import MissionItem
from tests.e2e_kit import free_udp_port


def from_sdk(item: Any) -> MissionItem:
    """Our MissionItem from MAVSDK's mission_raw MissionItem (the same wire fields)."""
    return MissionItem(
        seq=item.seq,
        frame=item.frame,
        command=item.command,
        current=item.current,
        autocontinue=item.autocontinue,
        param1=item.param1,
        param2=item.param2,
        param3=item.param3,
        param4=item.param4,
        x=item.x,
        y=item.y,
        z=item.z,
        mission_type=item.mission_type,
    )


@dataclass
class MavsdkServer:
    """Where the server listens and what it received: ``(result, plan)`` per upload."""

    port: int
    plans: list[Any] = field(default_factory=list)
    arrived: threading.Event = field(default_factory=threading.Event)


@contextmanager
def mission_raw_server() -> Iterator[MavsdkServer]:
    """Run a MAVSDK autopilot component with MissionRawServer; it listens (udpin)."""
    import mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
    sdk = mavsdk.Mavsdk(cfg)
    server = MavsdkServer(free_udp_port())
    assert sdk.add_any_connection(f"udpin://127.0.0.1:{server.port}") == 0
    plugin = MissionRawServer(sdk.server_component())

    def on_mission(result: Any, plan: Any, _ud: Any) -> None:
        server.plans.append((int(result), plan))
        server.arrived.set()

    plugin.subscribe_incoming_mission(on_mission)
    try:
        yield server
    finally:
        plugin.destroy()
        sdk.destroy()
