"""The lane search: free tangent lines are exact, the search over them is exact for the set."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mavmission.planning import optimal
from mavmission.planning.geometry import check_path, path_cost
from mavmission.planning.lanes import disc_lines, fan_lines, lane_search
from mavmission.planning.optimal import plan_optimal
from mavmission.planning.problem import Problem
from mavmission.planning.spatial import Obstacles


def field(seed: int, n: int, rmin: float = 1.0, rmax: float = 6.0) -> Problem:
    rng = np.random.default_rng(seed)
    return Problem(
        start=(2.0, 50.0),
        goal=(98.0, 50.0),
        centers=rng.uniform(10, 90, size=(n, 2)),
        radii=rng.uniform(rmin, rmax, size=n),
        bounds=((0.0, 0.0), (100.0, 100.0)),
    )


def brute_tangents(
    c: np.ndarray, r: np.ndarray, i: int, clear: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every common tangent chord of disc i that stays ``clear`` away from every other disc."""
    out = []
    for j in range(len(r)):
        if j == i:
            continue
        w = c[j] - c[i]
        d = float(np.hypot(*w))
        uw = w / d
        pw = np.array([-uw[1], uw[0]])
        for sg in (1.0, -1.0):
            rr = (r[i] - sg * r[j]) / d
            if abs(rr) >= 1.0 or (sg < 0 and d <= r[i] + r[j]):
                continue
            h = math.sqrt(1 - rr * rr)
            for pm in (1.0, -1.0):
                nrm = rr * uw + pm * h * pw
                p1 = c[i] + r[i] * nrm
                p2 = c[j] + sg * r[j] * nrm
                ok = True
                for k in range(len(r)):
                    if k in (i, j):
                        continue
                    seg = p2 - p1
                    t = np.clip((c[k] - p1) @ seg / (seg @ seg), 0.0, 1.0)
                    if np.hypot(*(c[k] - p1 - t * seg)) < r[k] + clear:
                        ok = False
                        break
                inside = all(
                    0.0 + clear <= p[ax] <= 100.0 - clear for p in (p1, p2) for ax in range(2)
                )
                if ok and inside:
                    out.append((p1, (p2 - p1) / np.hypot(*(p2 - p1))))
    return out


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.integers(2, 40))
def test_every_line_run_is_free_and_tangent_to_its_disc(seed: int, n: int) -> None:
    prob = field(seed, n)
    obs = Obstacles.from_problem(prob)
    i = seed % n
    lines = disc_lines(obs, obs.c[i], float(obs.r[i]), 2, 1024, skip=i)
    for p, u, lo, hi in zip(lines.p, lines.u, lines.lo, lines.hi, strict=True):
        a, b = p + lo * u, p + hi * u
        assert check_path([tuple(a), tuple(b)], prob.centers, prob.radii, bounds=prob.bounds).ok
        rel = obs.c[i] - p
        dist = abs(float(u[0] * rel[1] - u[1] * rel[0]))
        assert dist == pytest.approx(obs.r[i], abs=1e-6)
        assert lo <= 0.0 <= hi


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.integers(30, 120), st.integers(3, 25))
def test_lines_to_the_nearest_discs_only_are_free_sub_runs_of_the_full_fan(
    seed: int, n: int, nearest: int
) -> None:
    # Dense small discs, so that the left-out discs really could cut a long run.
    prob = field(seed, n, 0.5, 2.0)
    obs = Obstacles.from_problem(prob)
    i = seed % n
    full = disc_lines(obs, obs.c[i], float(obs.r[i]), 2, 1024, skip=i)
    near = disc_lines(obs, obs.c[i], float(obs.r[i]), 2, 1024, skip=i, nearest=nearest)
    for p, u, lo, hi in zip(near.p, near.u, near.lo, near.hi, strict=True):
        a, b = p + lo * u, p + hi * u
        assert check_path([tuple(a), tuple(b)], prob.centers, prob.radii, bounds=prob.bounds).ok
        same = (np.hypot(*(full.p - p).T) < 1e-9) & (np.abs(full.u @ u - 1.0) < 1e-12)
        assert same.sum() == 1, "a line the full fan does not have"
        k = int(np.argmax(same))
        assert full.lo[k] - 1e-9 <= lo <= hi <= full.hi[k] + 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_clear_tangent_is_missed(seed: int) -> None:
    prob = field(seed, 25, 1.0, 3.0)
    obs = Obstacles.from_problem(prob)
    for i in range(0, 25, 6):
        lines = disc_lines(obs, obs.c[i], float(obs.r[i]), 2, 2048, skip=i)
        for p1, u in brute_tangents(obs.c, obs.r, i, clear=0.5):
            near = np.hypot(*(lines.p - p1).T) < 1e-5
            same = np.abs(lines.u @ u - 1.0) < 1e-9
            assert np.any(near & same), f"tangent from {p1} along {u} missing"


def test_one_circle_gives_the_exact_tangent_corner() -> None:
    prob = Problem(
        start=(0.0, 0.0), goal=(100.0, 0.0), centers=np.array([[50.0, 0.0]]), radii=np.array([10.0])
    )
    obs = Obstacles.from_problem(prob)
    start, goal = np.array(prob.start), np.array(prob.goal)
    path = lane_search(fan_lines(obs, np.array([0]), start, goal), start, goal, 10.0)
    assert path is not None and len(path) == 3
    h = math.sqrt(250000.0 / 2400.0)
    assert path_cost(path, 10.0) == pytest.approx(2 * math.hypot(50.0, h) + 10.0, abs=1e-5)
    assert check_path(path, prob.centers, prob.radii).ok


def u_trap(extra: int = 150) -> Problem:
    """A U of overlapping discs open toward -x around the start; the goal behind it."""
    wall = []
    for y in np.arange(30.0, 70.1, 2.0):
        wall.append((60.0, y))
    for x in np.arange(30.0, 60.0, 2.0):
        wall.extend([(x, 30.0), (x, 70.0)])
    rng = np.random.default_rng(7)
    rand = rng.uniform(0, 100, size=(extra, 2))
    keep = (np.abs(rand[:, 0] - 45) > 20) | (np.abs(rand[:, 1] - 50) > 25)
    centers = np.vstack([np.array(wall), rand[keep]])
    radii = np.concatenate([np.full(len(wall), 1.6), np.full(int(keep.sum()), 1.0)])
    return Problem(
        start=(50.0, 50.0),
        goal=(90.0, 50.0),
        centers=centers,
        radii=radii,
        bounds=((0.0, 0.0), (100.0, 100.0)),
    )


def test_lane_stage_only_ever_lowers_the_cost(monkeypatch: pytest.MonkeyPatch) -> None:
    prob = u_trap()
    with_lanes = plan_optimal(prob)
    monkeypatch.setattr(optimal, "_lane_stage", lambda *a, **k: None)
    without = plan_optimal(prob)
    assert with_lanes.found and without.found
    assert check_path(with_lanes.waypoints, prob.centers, prob.radii, bounds=prob.bounds).ok
    assert with_lanes.cost <= without.cost + 1e-9
    assert with_lanes.cost >= with_lanes.lower_bound


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 3.0, 10.0, 40.0]))
@example(695, 0.0)  # free turns and unreachable lines: inf turns x 0 must not be NaN
@example(696, 0.0)
def test_large_random_maps_give_valid_deterministic_paths(seed: int, tc: float) -> None:
    # Above CHORD_MAX_N obstacles, so the lane search runs.
    rng = np.random.default_rng(seed)
    n = int(rng.integers(optimal.CHORD_MAX_N + 1, 160))
    prob = Problem(
        start=(2.0, float(rng.uniform(5, 95))),
        goal=(98.0, float(rng.uniform(5, 95))),
        centers=rng.uniform(8, 92, size=(n, 2)),
        radii=rng.uniform(0.5, 4.0, size=n),
        bounds=((0.0, 0.0), (100.0, 100.0)),
        turn_cost=tc,
        time_limit=30.0,
    )
    res = plan_optimal(prob)
    if not res.found:
        assert res.status.value in ("no_path", "exhausted")
        return
    assert check_path(res.waypoints, prob.centers, prob.radii, bounds=prob.bounds).ok
    assert res.cost >= res.lower_bound - 1e-9
    assert plan_optimal(prob).waypoints == res.waypoints


@pytest.mark.parametrize("seed", [11, 12])
def test_band_lanes_on_dense_maps_give_valid_bounded_deterministic_paths(
    monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    # The band mode (extra discs near the guides, nearest-neighbour fans) runs only on big
    # maps; lower its threshold so a small dense map exercises it.
    rng = np.random.default_rng(seed)
    n = 400
    prob = Problem(
        start=(2.0, 2.0),
        goal=(98.0, 98.0),
        centers=rng.uniform(5, 95, size=(n, 2)),
        radii=rng.uniform(0.8, 2.0, size=n),
        bounds=((0.0, 0.0), (100.0, 100.0)),
        time_limit=60.0,
    )
    monkeypatch.setattr(optimal, "LANE_BAND_N", 100)
    monkeypatch.setattr(optimal, "LANE_NEAREST", 60)
    band = plan_optimal(prob)
    assert band.found
    assert check_path(band.waypoints, prob.centers, prob.radii, bounds=prob.bounds).ok
    assert band.lower_bound - 1e-9 <= band.cost
    assert plan_optimal(prob).waypoints == band.waypoints
