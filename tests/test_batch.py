"""`mavmission batch`: many maps on Dask give exactly what single `plan` runs give.

Real clusters only, all on loopback: a ``LocalCluster`` of worker processes, and real
``dask scheduler`` / ``dask worker`` processes on free ports. Workers are killed for real
(SIGKILL) and the client too. Every test stops by itself (pytest-timeout, and timeouts on
every wait and subprocess).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from mavmission.batch.engine import (
    BatchOptions,
    BatchProgress,
    MapInput,
    collect_maps,
    plan_map,
)
from mavmission.cli import main
from mavmission.errors import InputError
from tests.batchkit import (
    BAD_MAP,
    ENCLOSED,
    MISSIONS,
    dask_cluster,
    stop,
    wait_for,
    write_fields,
)
from tests.e2e_kit import run_cli

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.timeout(180)

#: Keys of the ``plan --json`` object that depend on the clock or on where files went.
VOLATILE = {"time_s", "timings_s", "files", "plot", "batch"}


def comparable(result: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in result.items() if k not in VOLATILE}
    if "legs" in out:  # each leg carries its own planning time
        out["legs"] = [{k: v for k, v in leg.items() if k not in VOLATILE} for leg in out["legs"]]
    return out


def single_plan(path: Path, tmp: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    """What `mavmission plan MAP --json -o tmp/single.plan` prints, run in this process."""
    capsys.readouterr()
    main(["plan", str(path), "--json", "-o", str(tmp / "single.plan")])
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


def batch_cli(*args: str | os.PathLike[str], timeout: float = 120.0) -> Any:
    return run_cli("batch", *args, timeout=timeout)


def summary(outdir: Path) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads((outdir / "summary.json").read_text())
    return doc


# --------------------------------------------------------------------------- local cluster


def test_two_local_workers_give_what_single_plan_runs_give(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from distributed import Client

    from mavmission.batch.engine import local_cluster, plan_many

    maps = [*write_fields(tmp_path / "maps", range(3), 30), MISSIONS / "demo.yaml"]
    options = BatchOptions(files=("plan", "wpl"))
    with local_cluster(2) as cluster, Client(cluster) as client:
        workers = set(client.scheduler_info()["workers"])
        outcomes = list(plan_many(maps, client, options=options))
    assert len(workers) == 2
    assert all(w.startswith("tcp://127.0.0.1:") for w in workers)
    by_name = {o.name: o for o in outcomes}
    assert sorted(by_name) == sorted(p.stem for p in maps)
    for path in maps:
        got = by_name[path.stem]
        assert got.status == "ok", got.error
        assert got.worker in workers
        assert sorted(got.files) == ["mission.plan", "mission.waypoints"]
        assert got.result is not None
        single = single_plan(path, tmp_path, capsys)
        assert comparable(got.result) == comparable(single)
        assert got.files["mission.plan"] == (tmp_path / "single.plan").read_bytes()


def test_one_bad_and_one_unsolvable_map_among_good_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    maps = tmp_path / "maps"
    good = write_fields(maps, range(3), 40, clear_line=True)
    (maps / "bad.yaml").write_text(BAD_MAP)
    shutil.copy(ENCLOSED, maps / "enclosed.yaml")
    out = tmp_path / "out"
    done = batch_cli(
        maps,
        tmp_path / "missing.yaml",
        *("-o", out, "--workers", "2", "--json", "--files", "plan,wpl,geojson", "--plot"),
    )
    assert done.returncode == 2, done.stderr
    doc = json.loads(done.stdout)
    assert doc == summary(out)
    assert doc["workers"] == 2 and doc["cluster"] == "local" and doc["exit_code"] == 2
    status = {r["name"]: r for r in doc["rows"]}
    assert {n: r["status"] for n, r in status.items()} == {
        **{p.stem: "ok" for p in good},
        "bad": "bad_input",
        "enclosed": "no_path",
        "missing": "bad_input",
    }
    expected = ["bad", "enclosed", *(p.stem for p in good), "missing"]
    assert [r["name"] for r in doc["rows"]] == expected
    assert "obstacles[1].radius" in status["bad"]["error"]
    assert str(maps / "bad.yaml") in status["bad"]["error"]
    assert "file not found" in status["missing"]["error"]
    assert "enclosed" in status["enclosed"]["error"]
    assert doc["counts"] == {"ok": 3, "timeout": 0, "no_path": 1, "bad_input": 2, "failed": 0}

    kinds = ("mission.plan", "mission.waypoints", "mission.geojson")
    for path in good:
        folder = out / path.stem
        assert {p.name for p in folder.iterdir()} == {*kinds, "plan.png", "result.json"}
        result = json.loads((folder / "result.json").read_text())
        assert result["map"] == str(path)
        assert result["files"] == [str(folder / n) for n in kinds]
        assert result["plot"] == str(folder / "plan.png")
        assert result["turns"] == 0 and result["batch"]["status"] == "ok"
    assert not (out / "enclosed" / "mission.plan").exists()
    assert json.loads((out / "enclosed" / "result.json").read_text())["error"] == "no_path"
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [
        "map",
        "name",
        "status",
        "cost",
        "turns",
        "lower_bound",
        "gap",
        "plan_s",
        "worker",
        "attempts",
        "error",
    ]
    assert [r["status"] for r in rows] == [r["status"] for r in doc["rows"]]
    assert all(float(r["gap"]) == 1.0 for r in rows if r["status"] == "ok")

    # Without the bad input, no path decides: exit 3. All four come from --resume: no
    # cluster starts.
    capsys.readouterr()
    again = [*map(str, good), str(maps / "enclosed.yaml"), "-o", str(out), "--resume"]
    assert main(["batch", *again, "--json", "--files", "plan,wpl,geojson", "--plot"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["resumed"] == 4 and doc["cluster"] == "none (nothing to plan)"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--workers", "0"], "--workers must be at least 1"),
        (["--files", "plan,kml"], "--files: unknown kind 'kml'"),
        (["--scheduler", "nonsense"], "expected tcp://HOST:PORT"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers sizes a local"),
        (["--map-timeout", "0"], "expected a number > 0"),
    ],
)
def test_bad_options_fail_before_any_map_is_planned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], words: str
) -> None:
    try:
        code = main(["batch", str(MISSIONS / "demo.yaml"), "-o", str(tmp_path / "out"), *args])
    except SystemExit as exc:  # argparse's own checks
        code = int(str(exc.code))
    assert code == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_two_maps_with_one_name_are_refused(tmp_path: Path) -> None:
    for folder in ("a", "b"):
        write_fields(tmp_path / folder, [1], 10, clear_line=True)
    with pytest.raises(InputError, match="field-001"):
        collect_maps([str(tmp_path / "a"), str(tmp_path / "b")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no map files"):
        collect_maps([str(tmp_path / "empty")])


def test_the_planner_time_limit_is_reported_as_a_timeout() -> None:
    text = (MISSIONS / "dense-forest.yaml").read_text()
    item = MapInput.from_text("dense-forest", "dense-forest.yaml", text)
    got = plan_map(item, BatchOptions(time_limit=0.05))
    assert got.status == "timeout", got.error
    assert got.result is not None and got.result["status"] == "timeout"
    assert got.worker == "local"


# --------------------------------------------------------------------------- resume


def test_resume_after_the_client_was_killed_plans_only_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    maps = write_fields(tmp_path / "maps", range(8), 30)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mavmission", "batch", str(tmp_path / "maps"), "-o", str(out)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.Popen(
        [*cmd, "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    try:

        def finished() -> list[Path]:
            return sorted(out.glob("*/result.json"))

        wait_for(lambda: len(finished()) >= 3, 90, "three maps to finish")
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its local cluster, mid-batch
        proc.wait(10)
    finally:
        stop(proc)
    first = {p.parent.name: p.read_bytes() for p in finished()}
    assert 3 <= len(first) < len(maps)
    assert not (out / "summary.json").exists()

    capsys.readouterr()
    again = [str(tmp_path / "maps"), "-o", str(out), "--workers", "2", "--resume", "--json"]
    assert main(["batch", *again]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["resumed"] == len(first)
    assert {r["name"] for r in doc["rows"] if r["resumed"]} == set(first)
    assert doc["counts"]["ok"] == len(maps)
    for name, data in first.items():
        assert (out / name / "result.json").read_bytes() == data  # not planned again


def test_resume_plans_again_when_the_map_or_the_options_changed(tmp_path: Path) -> None:
    from mavmission.batch.output import previous_outcome, record

    (path,) = write_fields(tmp_path / "maps", [7], 20, clear_line=True)
    item = MapInput.from_text(path.stem, str(path), path.read_text())
    options = BatchOptions()
    record(tmp_path, plan_map(item, options), options)
    again = previous_outcome(tmp_path, item, options)
    assert again is not None and again.resumed and again.status == "ok"
    assert again.result is not None and again.result["cost"] > 0
    changed = MapInput.from_text(item.name, item.source, item.text.replace("20", "25", 1))
    assert previous_outcome(tmp_path, changed, options) is None
    assert previous_outcome(tmp_path, item, BatchOptions(fence=False)) is None
    assert previous_outcome(tmp_path, item, BatchOptions(files=("plan", "wpl"))) is None


# --------------------------------------------------------------------------- real cluster


def test_a_real_scheduler_and_workers_on_loopback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    maps = [*write_fields(tmp_path / "maps", range(2), 30), MISSIONS / "demo.yaml"]
    out = tmp_path / "out"
    with dask_cluster(2, tmp_path) as address:
        done = batch_cli(*maps, "-o", out, "--scheduler", address, "--json")
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["cluster"] == address and doc["workers"] == 2
    for row, path in zip(doc["rows"], maps, strict=True):
        assert row["status"] == "ok" and row["worker"].startswith("tcp://127.0.0.1:")
        result = json.loads((out / path.stem / "result.json").read_text())
        assert comparable(result) == comparable(single_plan(path, tmp_path, capsys))


# --------------------------------------------------------------------------- faults


def _pids(client: Any) -> dict[str, int]:
    return dict(client.run(os.getpid))


def test_a_worker_killed_mid_batch_does_not_lose_its_maps(tmp_path: Path) -> None:
    from distributed import Client

    from mavmission.batch.engine import local_cluster, plan_many

    maps = write_fields(tmp_path / "maps", range(5), 20)
    killed: list[str] = []
    outcomes = []
    with local_cluster(2) as cluster, Client(cluster) as client:
        for got in plan_many(maps, client):
            outcomes.append(got)
            if not killed:
                # Its next map is already running there: the worker dies mid-map.
                os.kill(_pids(client)[got.worker], signal.SIGKILL)
                killed.append(got.worker)
    assert sorted(o.name for o in outcomes) == sorted(p.stem for p in maps)
    assert all(o.status == "ok" for o in outcomes), [o.error for o in outcomes]
    assert killed[0] not in {o.worker for o in outcomes[1:]}


def test_a_map_whose_worker_dies_twice_is_reported_as_failed(tmp_path: Path) -> None:
    from distributed import Client

    from mavmission.batch.engine import local_cluster, plan_many

    started = threading.Condition()
    seen = [0]

    def on_progress(p: BatchProgress) -> None:
        with started:
            seen[0] = p.started
            started.notify_all()

    def killer(client: Any) -> None:
        for attempt in (1, 2):
            with started:
                started.wait_for(lambda a=attempt: seen[0] >= a, timeout=60)  # type: ignore[misc]
            for pid in _pids(client).values():
                os.kill(pid, signal.SIGKILL)

    heavy = MISSIONS / "dense-forest.yaml"  # 2-3 s of planning: killed long before it ends
    with local_cluster(1) as cluster, Client(cluster) as client:
        thread = threading.Thread(target=killer, args=(client,), daemon=True)
        thread.start()
        outcomes = list(plan_many([heavy, MISSIONS / "demo.yaml"], client, on_progress=on_progress))
        thread.join(30)
    by_name = {o.name: o for o in outcomes}
    assert by_name["dense-forest"].status == "failed"
    assert by_name["dense-forest"].attempts == 2
    assert "died 2 times" in by_name["dense-forest"].error
    assert by_name["demo"].status == "ok"


def test_a_map_over_its_hard_timeout_is_reported_and_its_worker_freed(tmp_path: Path) -> None:
    from distributed import Client

    from mavmission.batch.engine import local_cluster, plan_many

    # The thesis method searches dense-forest until its time limit (here 600 s): far past
    # the 5 s hard limit whatever the load. The straight-line map takes milliseconds.
    heavy = MISSIONS / "dense-forest.yaml"
    (quick,) = write_fields(tmp_path, [5], 20, clear_line=True)
    options = BatchOptions(algorithm="seed", time_limit=600)
    with local_cluster(1) as cluster, Client(cluster) as client:
        outcomes = list(plan_many([heavy, quick], client, options=options, map_timeout=5.0))
    by_name = {o.name: o for o in outcomes}
    assert by_name["dense-forest"].status == "timeout", outcomes
    assert "--map-timeout" in by_name["dense-forest"].error
    assert by_name[quick.stem].status == "ok", outcomes


# --------------------------------------------------------------------------- packaging


def test_without_distributed_batch_says_how_to_install_it(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['distributed'] = None\n"
        "from mavmission.cli import main\n"
        f"raise SystemExit(main(['batch', {str(MISSIONS / 'demo.yaml')!r}, '-o', "
        f"{str(tmp_path / 'out')!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "pip install 'mavmission[batch]'" in done.stderr
    assert "Traceback" not in done.stderr


def test_cli_start_up_does_not_import_dask() -> None:
    code = (
        "import sys, mavmission.batch.engine, mavmission.batch.output\n"
        "from mavmission.cli import build_parser\n"
        "build_parser()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "[]", done.stderr
