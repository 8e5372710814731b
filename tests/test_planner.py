"""Planner dispatch, its independent re-check, and the ``mavmission plan`` command."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavmission.cli import main
from mavmission.errors import InputError
from mavmission.planning.dispatch import plan
from mavmission.planning.problem import PlanResult, PlanStatus, Problem

HEADER = """version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
altitude: 30
bounds: {min: [0.0, 0.0], max: [100.0, 100.0]}
"""


def write_map(tmp_path: Path, body: str, name: str = "map.yaml") -> Path:
    path = tmp_path / name
    path.write_text(HEADER + body)
    return path


ONE_DISC = """start: [0.0, 50.0]
goal: [100.0, 50.0]
obstacles:
  - {center: [50.0, 50.0], radius: 10.0}
"""


def ring_map() -> str:
    lines = ["start: [5.0, 50.0]", "goal: [70.0, 50.0]", "obstacles:"]
    for k in range(16):
        a = 2 * np.pi * k / 16
        lines.append(
            f"  - {{center: [{70 + 12 * np.cos(a):.6f}, {50 + 12 * np.sin(a):.6f}], radius: 3.0}}"
        )
    return "\n".join(lines) + "\n"


def problem_one_disc(**kw: object) -> Problem:
    return Problem(
        start=(0.0, 50.0),
        goal=(100.0, 50.0),
        centers=np.array([[50.0, 50.0]]),
        radii=np.array([10.0]),
        **kw,  # type: ignore[arg-type]
    )


def test_plan_dispatches_and_validates() -> None:
    res = plan(problem_one_disc())
    assert res.found and res.algorithm == "optimal"
    assert res.cost >= res.lower_bound


def test_unknown_algorithm_is_input_error() -> None:
    with pytest.raises(InputError, match="unknown algorithm 'astar'"):
        plan(problem_one_disc(), "astar")


def test_seed_dispatch_gives_a_checked_thesis_path() -> None:
    res = plan(problem_one_disc(), "seed")
    assert res.found and res.algorithm == "seed"
    assert res.cost >= res.lower_bound


def test_invalid_path_is_never_returned() -> None:
    from mavmission.planning.dispatch import _verified

    prob = problem_one_disc()
    bad = PlanResult(
        algorithm="optimal",
        status=PlanStatus.SOLVED,
        waypoints=((0.0, 50.0), (100.0, 50.0)),  # straight through the disc
        lower_bound=100.0,
    )
    out = _verified(prob, bad, 0.1)
    assert not out.found and out.status is PlanStatus.EXHAUSTED
    assert "inside obstacle 0" in out.reason
    good = plan(prob)
    assert _verified(prob, good, 0.1) == good
    # A path that violates max_turn_deg is rejected too.
    limited = dataclasses.replace(prob, max_turn_deg=5.0)
    assert not _verified(limited, good, 0.1).found


def test_cli_plan_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path, ONE_DISC)
    assert main(["plan", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("path", "length", "turns", "cost", "lower_bound", "algorithm", "time_s"):
        assert key in out
    assert out["path"][0] == [0.0, 50.0] and out["path"][-1] == [100.0, 50.0]
    assert out["turns"] == len(out["path"]) - 2 == 1
    assert out["cost"] == pytest.approx(out["length"] + 10 * out["turns"])
    assert out["lower_bound"] <= out["cost"]


def test_cli_turn_cost_override_and_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_map(tmp_path, ONE_DISC)
    assert main(["plan", str(path), "--turn-cost", "0"]) == 0
    text = capsys.readouterr().out
    assert "optimal" in text and "turns" in text and "lower bound" in text and "gap" in text
    assert "x 0" in text


def test_cli_no_path_exit_3_json(tmp_path: Path) -> None:
    path = write_map(tmp_path, ring_map())
    proc = subprocess.run(
        [sys.executable, "-m", "mavmission", "plan", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 3
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    out = json.loads(lines[0])
    assert out["error"] == "no_path"
    assert out["reason"].startswith("goal is enclosed by obstacles obstacles[")


def test_cli_no_path_human(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path, ring_map())
    assert main(["plan", str(path)]) == 3
    err = capsys.readouterr().err
    assert "no path" in err and "enclosed" in err and "Traceback" not in err


def test_cli_bad_inputs_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path, ONE_DISC)
    assert main(["plan", str(path), "--plot", "out.pdf"]) == 2
    assert "png or .svg" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "missing.yaml")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(path), "--turn-cost", "-1"])
    assert exc.value.code == 2
    assert not (tmp_path / "out.pdf").exists()


def test_cli_tiny_time_limit_never_hangs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(7)
    lines = ["start: [2.0, 2.0]", "goal: [98.0, 98.0]", "obstacles:"]
    for x, y in rng.uniform(5, 95, size=(1500, 2)):
        lines.append(f"  - {{center: [{x:.4f}, {y:.4f}], radius: 0.6}}")
    path = write_map(tmp_path, "\n".join(lines) + "\n")
    import time

    t = time.monotonic()
    code = main(["plan", str(path), "--json", "--time-limit", "0.05"])
    assert time.monotonic() - t < 20.0
    out = json.loads(capsys.readouterr().out)
    if code == 0:
        assert out["cost"] >= out["lower_bound"]
    else:
        assert code == 3 and out["error"] == "no_path"
        assert "time limit" in out["reason"] or "enclosed" in out["reason"]
