"""End to end: the installed ``mavmission`` command against real sockets on 127.0.0.1.

Every run is a subprocess with a timeout. Vehicles are the bundled fake autopilot (also a
subprocess, ``mavmission fake-autopilot``, on a free port, stopping by itself) and MAVSDK's
``mission_raw_server`` as an independent vehicle. What the vehicle holds is compared item by
item with what the written ``.plan`` says, read back by an independent parser (e2e_kit).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mavmission.mavlink.fake import spawn_fake_autopilot
from tests.e2e_kit import (
    CMD_TAKEOFF,
    DEMO,
    ENCLOSED,
    ORCHARD,
    assert_same_items,
    assert_vehicle_holds_plan,
    console_script,
    files_in,
    free_udp_port,
    plan_lists,
    run_cli,
    store_lists,
)
from tests.mavsdk_kit import MavsdkServer, from_sdk, mission_raw_server

FAKE_LIFETIME_S = 45.0  # the fake stops by itself even if a test dies
MAPS = {"px4": DEMO, "ardupilot": ORCHARD}


def _no_traceback(out: Any) -> None:
    assert "Traceback" not in out.stderr, out.stderr
    assert "Traceback" not in out.stdout, out.stdout


def _plan_and_upload(
    tmp_path: Path,
    map_file: Path,
    fake_flavour: str,
    *extra: str,
    fake_args: tuple[str, ...] = (),
    fake_url: str = "udpin:127.0.0.1:0",
    client_url: str | None = None,
    timeout: float = 60.0,
) -> tuple[Any, Path, Path]:
    """Run ``plan --upload`` against a fresh fake; returns (result, .plan, store JSON)."""
    store = tmp_path / "store.json"
    plan = tmp_path / "mission.plan"
    args = ("--flavour", fake_flavour, "--store", str(store), *fake_args)
    with spawn_fake_autopilot(fake_url, *args, timeout_s=FAKE_LIFETIME_S) as fake:
        out = run_cli(
            "plan", map_file, "--upload", client_url or fake.url_for_client, "-o", plan,
            *extra, timeout=timeout,
        )  # fmt: skip
    # The fake has stopped (SIGTERM), which writes the store one last time.
    return out, plan, store


# --------------------------------------------------------------------------- the demo


def test_demo_plans_uploads_verifies_and_prints_the_read_back(tmp_path: Path) -> None:
    out_dir = tmp_path / "demo out"
    # The README's command, through the console script when it is installed, from an
    # unrelated directory: the demo must find its bundled map by itself.
    exe = console_script()
    out = run_cli(
        "demo", "--out-dir", out_dir, cwd=tmp_path, timeout=60, exe=[exe] if exe else None
    )
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    for name in ("mission.plan", "mission.waypoints", "mission.geojson", "plan.png"):
        assert (out_dir / name).stat().st_size > 0, name
    assert (out_dir / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "verified by read-back" in out.stdout
    assert "read back from the fake autopilot" in out.stdout
    table = out.stdout.split("read back from the fake autopilot", 1)[1]
    mission, fence = plan_lists(out_dir / "mission.plan")
    # One table row per item held, mission then fence, named as in the .plan.
    rows = [line for line in table.splitlines() if line.startswith("│")]
    assert len(rows) == len(mission) + len(fence), table
    assert "NAV_TAKEOFF" in rows[0]
    assert sum("NAV_WAYPOINT" in r for r in rows) == sum(i.command == 16 for i in mission)
    assert "demo complete" in out.stdout
    json.loads((out_dir / "mission.geojson").read_text())


def test_demo_unwritable_out_dir_is_bad_input(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory\n")
    out = run_cli("demo", "--out-dir", blocker / "demo", cwd=tmp_path, timeout=30)
    _no_traceback(out)
    assert out.returncode == 2, out.stderr
    assert "a-file" in out.stderr
    assert files_in(tmp_path) == ["a-file"]


# --------------------------------------------------------------------------- our fake


@pytest.mark.parametrize("fence", [True, False], ids=["fence", "no-fence"])
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_main_job_against_fake_holds_exactly_the_plan(
    tmp_path: Path, flavour: str, fence: bool
) -> None:
    wpl = tmp_path / "mission.waypoints"
    out, plan, store = _plan_and_upload(
        tmp_path,
        MAPS[flavour],
        flavour,
        "--json",
        "--wpl",
        str(wpl),
        "--fence" if fence else "--no-fence",
    )
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["upload"]["verified"] is True
    assert report["upload"]["firmware"] == flavour
    assert report["mission"]["firmware"] == flavour
    assert report["warnings"] == []
    held = store_lists(store)
    assert_vehicle_holds_plan(held, plan, flavour, fence=fence)
    assert report["mission"]["items"] == len(held["mission"])
    assert report["mission"]["fence_items"] == len(held["fence"])
    assert report["upload"]["items"] == len(held["mission"]) + len(held["fence"])
    if flavour == "ardupilot":
        # The WPL file is what MAVProxy/Mission Planner would upload: home line 0 included.
        rows = [line.split("\t") for line in wpl.read_text().splitlines()[1:]]
        assert [int(r[3]) for r in rows] == [i.command for i in held["mission"]]
        assert [int(r[0]) for r in rows] == list(range(len(rows)))


@pytest.mark.parametrize(("flavour", "seed"), [("px4", 1), ("px4", 2), ("ardupilot", 3)])
def test_main_job_through_20_percent_loss(tmp_path: Path, flavour: str, seed: int) -> None:
    # ArduPilot re-requests only once a second: its run goes without the fence to stay short.
    fence = flavour == "px4"
    out, plan, store = _plan_and_upload(
        tmp_path,
        MAPS[flavour],
        flavour,
        "--json",
        "--algorithm",
        "seed",
        "--fence" if fence else "--no-fence",
        fake_args=("--loss", "0.2", "--seed", str(seed)),
    )
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["upload"]["verified"] is True
    assert_vehicle_holds_plan(store_lists(store), plan, flavour, fence=fence)


def test_map_for_px4_uploaded_to_ardupilot_gets_the_ardupilot_encoding(tmp_path: Path) -> None:
    """The vehicle's heartbeat wins: a PX4 list on ArduPilot would lose its takeoff as home."""
    out, plan, store = _plan_and_upload(
        tmp_path, DEMO, "ardupilot", "--json", "--algorithm", "seed"
    )
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["upload"]["firmware"] == "ardupilot"
    assert "ardupilot" in " ".join(report["warnings"])
    assert "warning" in out.stderr
    # A .plan keeps home out of its item list for either firmware, so the same check holds.
    assert_vehicle_holds_plan(store_lists(store), plan, "ardupilot", fence=True)


def test_main_job_over_tcp_like_ardupilot_sitl(tmp_path: Path) -> None:
    """ArduPilot SITL serves MAVLink on tcp:127.0.0.1:5760; the fake listens the same way."""
    out, plan, store = _plan_and_upload(
        tmp_path, ORCHARD, "ardupilot", "--json", "--algorithm", "seed",
        fake_url="tcpin:127.0.0.1:0",
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["upload"]["url"].startswith("tcp:127.0.0.1:")
    assert report["upload"]["verified"] is True
    assert_vehicle_holds_plan(store_lists(store), plan, "ardupilot", fence=True)


def test_main_job_listening_like_px4_sitl(tmp_path: Path) -> None:
    """PX4 SITL sends to the ground station's port (14550); we listen with udpin."""
    port = free_udp_port()
    svg = tmp_path / "p.svg"
    out, plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--plot", str(svg),
        fake_url=f"udpout:127.0.0.1:{port}", client_url=f"udpin:127.0.0.1:{port}",
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    assert_vehicle_holds_plan(store_lists(store), plan, "px4", fence=True)
    # The human summary names every stage.
    text = out.stdout
    for needle in ("planned with seed", "cost", "lower bound", "mission:", "wrote:"):
        assert needle in text, (needle, text)
    assert "verified by read-back" in text
    assert str(plan) in text and str(svg) in text
    assert svg.read_text().lstrip().startswith(("<?xml", "<svg"))


def test_main_job_amsl_altitudes(tmp_path: Path) -> None:
    out, plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--altitude-frame", "amsl"
    )
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    held = store_lists(store)
    assert_vehicle_holds_plan(held, plan, "px4", fence=True)
    waypoints = [i for i in held["mission"] if i.command == 16]
    assert waypoints and all(i.frame == 5 for i in waypoints)  # MAV_FRAME_GLOBAL_INT
    assert all(i.z == 488.0 + 30.0 for i in waypoints)  # demo: origin alt 488 + altitude 30


def _key_file(tmp_path: Path) -> Path:
    key = tmp_path / "signing.key"
    key.write_text("e2e signing passphrase\n")
    return key


def test_main_job_signed_to_a_chosen_system(tmp_path: Path) -> None:
    key = str(_key_file(tmp_path))
    out, plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--json", "--algorithm", "seed", "--signing-key", key,
        "--target-system", "7", fake_args=("--signing-key", key, "--sysid", "7"),
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    upload = json.loads(out.stdout)["upload"]
    assert upload["verified"] is True
    assert upload["target_system"] == 7
    assert_vehicle_holds_plan(store_lists(store), plan, "px4", fence=True)


def test_exit_4_unsigned_against_signed_vehicle_over_tcp(tmp_path: Path) -> None:
    key = str(_key_file(tmp_path))
    out, _plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--timeout", "1.5",
        fake_args=("--signing-key", key), fake_url="tcpin:127.0.0.1:0",
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "--signing-key" in out.stderr, out.stderr
    assert store_lists(store)["mission"] == []


def test_exit_4_unsigned_against_signed_vehicle_over_udp(tmp_path: Path) -> None:
    key = str(_key_file(tmp_path))
    out, _plan, _store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--timeout", "1",
        fake_args=("--signing-key", key),
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "--signing-key" in out.stderr, out.stderr


# --------------------------------------------------------------------------- MAVSDK's vehicle


@pytest.fixture
def mavsdk_vehicle() -> Iterator[MavsdkServer]:
    pytest.importorskip("mavsdk")
    with mission_raw_server() as vehicle:
        yield vehicle


def test_main_job_against_mavsdk_mission_raw_server(
    tmp_path: Path, mavsdk_vehicle: MavsdkServer
) -> None:
    plan = tmp_path / "mission.plan"
    # MAVSDK's server takes mission lists only; it listens, so we send first (udpout).
    out = run_cli(
        "plan", DEMO, "--no-fence", "--json", "-o", plan, "--timeout", "10",
        "--upload", f"udpout:127.0.0.1:{mavsdk_vehicle.port}",
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["upload"]["verified"] is True
    assert mavsdk_vehicle.arrived.wait(5)
    result, received = mavsdk_vehicle.plans[-1]
    assert result == 1  # MissionRawServerResult.SUCCESS
    got = [from_sdk(m) for m in received.mission_items]
    mission, _ = plan_lists(plan)
    expected = mission
    assert report["upload"]["firmware"] == "px4"  # MAVSDK's heartbeat: no home at seq 0
    assert got and got[0].command == CMD_TAKEOFF
    assert_same_items(expected, got, what="MAVSDK mission_raw_server")


# --------------------------------------------------------------------------- --json


def test_json_is_one_object_with_the_documented_keys(tmp_path: Path) -> None:
    out, plan, _ = _plan_and_upload(tmp_path, DEMO, "px4", "--json", "--no-verify")
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)  # the whole of stdout is one JSON value
    assert isinstance(report, dict)
    for key in (
        "path", "length", "turns", "cost", "lower_bound", "gap", "algorithm", "time_s",
        "status", "files", "upload", "mission", "turn_cost",
    ):  # fmt: skip
        assert key in report, key
    assert report["files"] == [str(plan)]
    assert report["algorithm"] == "optimal"
    assert report["status"] == "solved"
    assert math.isclose(report["cost"], report["length"] + report["turns"] * report["turn_cost"])
    assert report["lower_bound"] <= report["cost"] + 1e-9
    path = report["path"]
    assert path[0] == [0.0, 0.0] and path[-1] == [420.0, 260.0]  # demo start and goal
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
    assert math.isclose(length, report["length"], rel_tol=1e-9)
    bends = sum(
        abs((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])) > 1e-9
        for a, b, c in zip(path, path[1:], path[2:], strict=False)
    )
    assert report["turns"] == bends
    upload = report["upload"]
    for key in ("url", "target_system", "firmware", "items", "verified", "seconds"):
        assert key in upload, key
    assert upload["verified"] is False  # --no-verify: nothing was read back
    assert upload["target_system"] == 1
    mission, fence = plan_lists(plan)
    assert upload["items"] == len(mission) + len(fence)


# --------------------------------------------------------------------------- exit codes


def _bad_map(tmp_path: Path) -> Path:
    text = DEMO.read_text().replace("radius: 18, name: oak", "radius: -18, name: oak")
    assert "radius: -18" in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    return bad


def _outputs(tmp_path: Path) -> list[str]:
    o = tmp_path / "out"
    o.mkdir()
    return [
        "-o", str(o / "m.plan"), "--wpl", str(o / "m.waypoints"),
        "--geojson", str(o / "m.geojson"), "--plot", str(o / "m.png"),
    ]  # fmt: skip


EXIT_2_CASES: dict[str, tuple[list[str], str]] = {
    # name: (arguments after "plan", text the error must contain); {map}/{bad}/{tmp} filled in
    "bad-map": (["{bad}"], "bad.yaml: obstacles[1].radius: expected a radius > 0 metres (got -18)"),
    "not-yaml": (["{notyaml}"], "notyaml.yaml:3: not valid YAML"),
    "missing-map": (["{tmp}/nope.yaml"], "nope.yaml"),
    "bad-option-value": (["{map}", "--turn-cost", "-1"], "--turn-cost"),
    "unknown-option": (["{map}", "--frobnicate"], "--frobnicate"),
    "bad-url": (["{map}", "--upload", "bogus:1.2.3.4"], "bogus"),
    "bad-plot-suffix": (["{map}", "--plot", "{tmp}/p.jpg"], "p.jpg"),
    "bad-plan-suffix": (["{map}", "-o", "{tmp}/m.kml"], "m.kml"),
    "unwritable-output": (["{map}", "-o", "{tmp}/afile/m.plan"], "afile/m.plan"),
    "output-is-a-directory": (["{map}", "--geojson", "{tmp}"], "is a directory"),
    "missing-signing-key": (
        ["{map}", "--upload", "udpout:127.0.0.1:9", "--signing-key", "{tmp}/no.key"],
        "no.key",
    ),
}


@pytest.mark.parametrize("case", sorted(EXIT_2_CASES))
def test_exit_2_bad_input_clear_error_and_nothing_written(tmp_path: Path, case: str) -> None:
    args, needle = EXIT_2_CASES[case]
    (tmp_path / "afile").write_text("a file, not a directory\n")
    notyaml = tmp_path / "notyaml.yaml"
    notyaml.write_text("version: 1\nname: [unclosed\n")
    fill = {
        "{map}": str(DEMO),
        "{bad}": str(_bad_map(tmp_path)),
        "{notyaml}": str(notyaml),
        "{tmp}": str(tmp_path),
    }
    argv = []
    for a in args:
        for k, v in fill.items():
            a = a.replace(k, v)
        argv.append(a)
    before = files_in(tmp_path)
    with_outputs = ("bad-map", "not-yaml", "bad-url", "missing-signing-key")
    extra = _outputs(tmp_path) if case in with_outputs else []
    out = run_cli("plan", *argv, *extra, timeout=30)
    _no_traceback(out)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert needle in out.stderr, out.stderr
    assert out.stdout == ""
    after = [f for f in files_in(tmp_path) if f != "out"]
    assert after == before, "bad input must leave no files behind"


def test_exit_2_second_output_unwritable_leaves_no_first_output(tmp_path: Path) -> None:
    """All or nothing: a good -o next to an unwritable --wpl must not be half a job."""
    out = run_cli(
        "plan", DEMO, "-o", tmp_path / "m.plan", "--plot", tmp_path / "m.png",
        "--wpl", tmp_path / "no-such-dir" / "m.waypoints", timeout=30,
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 2, out.stderr
    assert "no-such-dir" in out.stderr
    assert files_in(tmp_path) == []


def test_exit_3_no_path_json_and_nothing_written(tmp_path: Path) -> None:
    out = run_cli("plan", ENCLOSED, "--json", *_outputs(tmp_path), timeout=60)
    _no_traceback(out)
    assert out.returncode == 3, out.stderr
    report = json.loads(out.stdout)
    assert report["error"] == "no_path"
    assert "enclosed" in report["reason"]
    assert files_in(tmp_path) == ["out"]


def test_exit_3_no_path_human(tmp_path: Path) -> None:
    out = run_cli("plan", ENCLOSED, "-o", tmp_path / "m.plan", timeout=60)
    _no_traceback(out)
    assert out.returncode == 3
    assert "no path" in out.stderr and "enclosed" in out.stderr
    assert files_in(tmp_path) == []


def test_exit_4_no_heartbeat_keeps_the_files(tmp_path: Path) -> None:
    port = free_udp_port()  # nothing listens there
    out = run_cli(
        "plan", DEMO, "--algorithm", "seed", "-o", tmp_path / "m.plan",
        "--upload", f"udpout:127.0.0.1:{port}",
        "--timeout", "1", timeout=30,
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "HEARTBEAT" in out.stderr and str(port) in out.stderr
    assert (tmp_path / "m.plan").is_file()  # a link failure never costs the files


def test_exit_4_wrong_target_system_says_what_was_heard(tmp_path: Path) -> None:
    out, _plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--target-system", "5", "--timeout", "1",
        fake_args=("--sysid", "7"),
    )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "system id 5" in out.stderr and "HEARTBEAT from system 7" in out.stderr, out.stderr
    assert store_lists(store)["mission"] == []


def test_exit_4_nack_no_space(tmp_path: Path) -> None:
    out, plan, store = _plan_and_upload(
        tmp_path,
        DEMO,
        "px4",
        "--algorithm",
        "seed",
        "--timeout",
        "5",
        fake_args=("--capacity", "2"),
    )
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "NO_SPACE" in out.stderr, out.stderr
    mission, _ = plan_lists(plan)
    assert str(len(mission)) in out.stderr  # says how many were offered
    assert store_lists(store)["mission"] == []


@pytest.mark.parametrize(
    ("fake_args", "needle"),
    [
        (("--nack", "DENIED"), "MAV_MISSION_DENIED"),
        (("--unsupported-command", "178"), "seq 1"),  # DO_CHANGE_SPEED follows the takeoff
        (("--early-ack",), "early MISSION_ACK"),
    ],
    ids=["denied", "unsupported", "early-ack"],
)
def test_exit_4_vehicle_refuses(tmp_path: Path, fake_args: tuple[str, ...], needle: str) -> None:
    out, _plan, store = _plan_and_upload(
        tmp_path, DEMO, "px4", "--algorithm", "seed", "--timeout", "3", fake_args=fake_args
    )
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert needle in out.stderr, out.stderr
    assert "verified" not in out.stdout
    if "--early-ack" not in fake_args:  # that vehicle (deliberately broken) keeps a part
        assert store_lists(store)["mission"] == []


def test_exit_4_vehicle_silent_mid_upload(tmp_path: Path) -> None:
    out, plan, store = _plan_and_upload(
        tmp_path,
        DEMO,
        "px4",
        "--algorithm",
        "seed",
        "--timeout",
        "1",
        fake_args=("--silent-after", "2"),
    )
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "item" in out.stderr and "acknowledged" in out.stderr, out.stderr
    assert "verified" not in out.stdout
    assert plan.is_file()
    assert store_lists(store)["mission"] == []  # PX4 keeps its old (empty) mission


def test_exit_1_internal_error_writes_nothing(tmp_path: Path) -> None:
    """A broken environment (not bad input): matplotlib refuses MPLBACKEND; exit 1, no files."""
    out = run_cli(
        "plan", DEMO, "--algorithm", "seed", "--plot", tmp_path / "p.png",
        "-o", tmp_path / "m.plan", env={"MPLBACKEND": "no-such-backend"}, timeout=30,
    )  # fmt: skip
    assert out.returncode == 1, (out.stdout, out.stderr)
    assert "no-such-backend" in out.stderr
    assert files_in(tmp_path) == []


def test_dry_run_sends_nothing_and_writes_files(tmp_path: Path) -> None:
    exe = console_script()
    if exe is None:
        pytest.skip("the mavmission console script is not installed")
    store = tmp_path / "store.json"
    plan = tmp_path / "m.plan"
    wpl = tmp_path / "m.waypoints"
    args = ("--flavour", "px4", "--store", str(store))
    with spawn_fake_autopilot("udpin:127.0.0.1:0", *args, timeout_s=FAKE_LIFETIME_S) as fake:
        out = run_cli(
            "plan", DEMO, "--algorithm", "seed", "--dry-run", "--upload", fake.url_for_client,
            "-o", plan, "--wpl", wpl, exe=[exe], timeout=60,
        )  # fmt: skip
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    assert "skipped (--dry-run)" in out.stdout
    assert plan.is_file() and wpl.is_file()
    assert store_lists(store) == {"mission": [], "fence": [], "rally": []}


# --------------------------------------------------------------------------- polygons


CITY = Path(__file__).resolve().parent.parent / "missions" / "city-block.yaml"


def test_polygon_fence_uploads_as_vertex_items_and_reads_back(tmp_path: Path) -> None:
    """The city block (buildings from GeoJSON, fence from QGC, no-fly zone from KML) fits the
    fake's 64 fence items only simplified; the vehicle then holds exactly the .plan."""
    out, plan, store = _plan_and_upload(tmp_path, CITY, "px4", "--json", "--fence-simplify")
    _no_traceback(out)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["upload"]["verified"] is True
    held = store_lists(store)
    assert_vehicle_holds_plan(held, plan, "px4", fence=True)
    commands = {it.command for it in held["fence"]}
    assert commands == {5001, 5002, 5004}  # inclusion ring, exclusion polygons, the crane


def test_an_unsimplified_polygon_fence_overflows_the_fake_and_says_so(tmp_path: Path) -> None:
    out, _, _ = _plan_and_upload(tmp_path, CITY, "px4")
    _no_traceback(out)
    assert out.returncode == 4, out.stderr
    assert "no space for 72 fence items" in out.stderr and "--fence-simplify" in out.stderr
