"""The ``optimal`` planner on hand-built maps with known answers, plus property tests."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavmission.planning.chords import chord_search
from mavmission.planning.geometry import check_path, path_cost
from mavmission.planning.lowerbound import enclosure_2d, enclosure_3d, length_bound_2d, min_turns_2d
from mavmission.planning.optimal import plan_optimal, turn_angles_deg
from mavmission.planning.problem import PlanStatus, Problem
from mavmission.planning.spatial import Obstacles


def make(
    start: tuple[float, ...],
    goal: tuple[float, ...],
    circles: list[tuple[tuple[float, ...], float]],
    **kw: object,
) -> Problem:
    dim = len(start)
    centers = np.array([c for c, _ in circles], float).reshape(-1, dim)
    radii = np.array([r for _, r in circles], float)
    return Problem(start=start, goal=goal, centers=centers, radii=radii, **kw)  # type: ignore[arg-type]


def valid(problem: Problem, path: tuple[tuple[float, ...], ...]) -> bool:
    return check_path(
        path, problem.centers, problem.radii, bounds=problem.bounds, z_limits=problem.z_limits
    ).ok


def test_free_line_has_no_turn() -> None:
    prob = make((0.0, 0.0), (100.0, 0.0), [((50.0, 30.0), 10.0)])
    res = plan_optimal(prob)
    assert res.status is PlanStatus.SOLVED
    assert res.waypoints == ((0.0, 0.0), (100.0, 0.0))
    assert res.turns == 0
    assert res.cost == pytest.approx(100.0)
    assert res.lower_bound == pytest.approx(100.0)


def test_one_circle_across_the_line_matches_the_hand_optimum() -> None:
    # Vertex (50, h) with both legs tangent to the circle: 50 h / sqrt(2500 + h^2) = 10.
    prob = make((0.0, 0.0), (100.0, 0.0), [((50.0, 0.0), 10.0)])
    h = math.sqrt(250000.0 / 2400.0)
    best = 2 * math.hypot(50.0, h) + 10.0
    res = plan_optimal(prob)
    assert valid(prob, res.waypoints)
    assert res.turns == 1
    assert res.cost == pytest.approx(best, abs=5e-3)
    # Lower bound: exact shortest length (tangents + arc) + one proven turn.
    arc = 10.0 * (math.pi - 2 * math.acos(10.0 / 50.0))
    shortest = 2 * math.sqrt(50.0**2 - 10.0**2) + arc
    assert res.lower_bound == pytest.approx(shortest + 10.0, abs=1e-6)
    assert res.cost >= res.lower_bound


def test_one_turn_path_beats_shorter_two_turn_refined_path() -> None:
    """The thesis's decision: 2 turns lose to 1 turn when it is shorter by less than 10."""
    r = 8.0
    prob = make((0.0, 0.0), (100.0, 0.0), [((35.0, 0.0), r), ((65.0, 0.0), r)])
    # Hand-built 2-turn path along the common tangent y = r (slightly lifted): shorter.
    y = r + 1e-3
    x1 = y / math.tan(math.asin(r / 35.0))
    two = ((0.0, 0.0), (x1, y + 1e-3), (100.0 - x1, y + 1e-3), (100.0, 0.0))
    assert valid(prob, two)
    # The best 1-turn path: vertex (50, h) with legs tangent to both circles.
    h = math.sqrt(64.0 * 2500.0 / (35.0**2 - 64.0))
    one_len = 2 * math.hypot(50.0, h)
    assert 0 < one_len - path_cost(two, 0.0) < 10.0
    res = plan_optimal(prob)
    assert valid(prob, res.waypoints)
    assert res.turns == 1
    assert res.cost == pytest.approx(one_len + 10.0, abs=5e-3)
    assert res.cost < path_cost(two, 10.0)


def ring(
    center: tuple[float, float], radius: float, count: int, r: float
) -> list[tuple[tuple[float, ...], float]]:
    out: list[tuple[tuple[float, ...], float]] = []
    for k in range(count):
        a = 2 * math.pi * k / count
        out.append(((center[0] + radius * math.cos(a), center[1] + radius * math.sin(a)), r))
    return out


def test_enclosed_goal_is_proved_unreachable_and_named() -> None:
    circles = [*ring((70.0, 50.0), 12.0, 16, 3.0), ((20.0, 20.0), 4.0)]
    prob = make((5.0, 50.0), (70.0, 50.0), circles, bounds=((0.0, 0.0), (100.0, 100.0)))
    res = plan_optimal(prob)
    assert res.status is PlanStatus.NO_PATH and not res.found
    assert res.reason.startswith("goal is enclosed by obstacles obstacles[")
    assert "obstacles[16]" not in res.reason  # the lone disc is not part of the ring
    assert res.time_s < 5.0


def test_start_enclosed_and_gap_in_ring_is_found() -> None:
    circles = ring((30.0, 30.0), 10.0, 14, 2.5)
    prob = make((30.0, 30.0), (90.0, 90.0), circles)
    enc = enclosure_2d(prob)
    assert enc is not None and enc.enclosed == "start"
    # Remove one disc: a gap opens and a valid path exists.
    opened = make((30.0, 30.0), (90.0, 90.0), circles[1:])
    assert enclosure_2d(opened) is None
    res = plan_optimal(opened)
    assert res.found and valid(opened, res.waypoints)


def test_wall_across_the_bounds_separates() -> None:
    wall = [((50.0, y), 2.5) for y in np.arange(0.0, 101.0, 4.0)]
    prob = make((10.0, 50.0), (90.0, 50.0), wall, bounds=((0.0, 0.0), (100.0, 100.0)))
    res = plan_optimal(prob)
    assert res.status is PlanStatus.NO_PATH
    assert "bounds" in res.reason
    # Without bounds the wall can be passed around its ends.
    free = make((10.0, 50.0), (90.0, 50.0), wall)
    assert plan_optimal(free).found


def test_start_inside_obstacle_is_no_path() -> None:
    prob = make((50.0, 0.0), (100.0, 0.0), [((50.0, 0.0), 5.0)])
    res = plan_optimal(prob)
    assert res.status is PlanStatus.NO_PATH
    assert "start is inside obstacle obstacles[0]" in res.reason


def test_lower_bound_single_disc_exact() -> None:
    prob = make((0.0, 0.0), (100.0, 0.0), [((50.0, 3.0), 10.0)])
    lb = length_bound_2d(prob, math.inf)
    d1 = math.hypot(50.0, 3.0)
    arc_angle = math.pi - math.acos(10.0 / d1) * 2 + (math.pi - 2 * math.atan2(50.0, 3.0)) * 0
    # Compute the exact value: tangent legs plus arc between the tangent points.
    ang = 2 * math.atan2(50.0, 3.0)  # angle s-c-g seen from the centre
    arc_angle = ang - 2 * math.acos(10.0 / d1)
    assert lb.exact
    assert lb.length == pytest.approx(2 * math.sqrt(d1**2 - 100.0) + 10.0 * arc_angle, abs=1e-6)


def test_two_turn_bound_behind_a_wall() -> None:
    # Start in a U open to the left, goal behind its bottom: no point sees both.
    u = [((50.0, y), 2.0) for y in np.arange(30.0, 71.0, 3.0)]
    u += [((x, 30.0), 2.0) for x in np.arange(20.0, 50.0, 3.0)]
    u += [((x, 70.0), 2.0) for x in np.arange(20.0, 50.0, 3.0)]
    prob = make((40.0, 50.0), (80.0, 50.0), u, bounds=((0.0, 0.0), (100.0, 100.0)))
    assert min_turns_2d(prob) == 2
    res = plan_optimal(prob)
    assert res.found and valid(prob, res.waypoints) and res.turns >= 2
    assert res.cost >= res.lower_bound
    assert res.lower_bound >= length_bound_2d(prob, math.inf).length + 20.0 - 1e-6
    # One disc across the line: a 1-turn path exists, so the bound must stay at 1.
    one = make((0.0, 0.0), (100.0, 0.0), [((50.0, 0.0), 10.0)])
    assert min_turns_2d(one) == 1


def test_max_turn_deg_is_respected_or_explained() -> None:
    # Start and goal on either side of a long wall: the free optimum doubles back sharply.
    circles = [((50.0, y), 3.0) for y in np.arange(-40.0, 41.0, 4.0)]
    box = ((0.0, -80.0), (100.0, 80.0))
    base = make((45.0, 0.0), (55.0, 0.0), circles, bounds=box)
    free = plan_optimal(base)
    assert free.found
    assert max(turn_angles_deg(free.waypoints)) > 90.0
    limited = make((45.0, 0.0), (55.0, 0.0), circles, bounds=box, max_turn_deg=60.0)
    res = plan_optimal(limited)
    if res.found:
        assert valid(limited, res.waypoints)
        assert max(turn_angles_deg(res.waypoints)) <= 60.0 + 1e-6
    else:
        assert "60" in res.reason


def test_3d_sphere_across_the_line() -> None:
    prob = make((0.0, 0.0, 10.0), (100.0, 0.0, 10.0), [((50.0, 0.0, 10.0), 10.0)])
    res = plan_optimal(prob)
    assert res.found and valid(prob, res.waypoints)
    assert res.turns >= 1
    assert res.cost >= res.lower_bound - 1e-9
    # Same optimum as the 2D hand computation (any plane through the line works).
    h = math.sqrt(250000.0 / 2400.0)
    assert res.cost == pytest.approx(2 * math.hypot(50.0, h) + 10.0, abs=0.05)


def test_3d_shell_around_goal_is_no_path() -> None:
    balls: list[tuple[tuple[float, ...], float]] = []
    golden = math.pi * (3 - math.sqrt(5))
    for k in range(200):
        z = 1 - 2 * (k + 0.5) / 200
        rad = math.sqrt(1 - z * z)
        a = golden * k
        balls.append(((60 + 12 * rad * math.cos(a), 60 + 12 * rad * math.sin(a), 60 + 12 * z), 3.0))
    prob = make(
        (10.0, 10.0, 10.0),
        (60.0, 60.0, 60.0),
        balls,
        bounds=((0.0, 0.0, 0.0), (100.0, 100.0, 100.0)),
    )
    assert enclosure_3d(prob) is not None
    res = plan_optimal(prob)
    assert res.status is PlanStatus.NO_PATH
    assert res.reason.startswith("goal is enclosed by obstacles obstacles[")


# ------------------------------------------------------------------ property tests


@st.composite
def random_maps(draw: st.DrawFn) -> Problem:
    seed = draw(st.integers(0, 2**31 - 1))
    n = draw(st.integers(1, 14))
    rng = np.random.default_rng(seed)
    centers = rng.uniform(15, 85, size=(n, 2))
    radii = rng.uniform(2, 12, size=n)
    start = (5.0, float(rng.uniform(5, 95)))
    goal = (95.0, float(rng.uniform(5, 95)))
    tc = float(draw(st.sampled_from([0.0, 5.0, 10.0, 30.0])))
    return Problem(
        start=start,
        goal=goal,
        centers=centers,
        radii=radii,
        bounds=((0.0, 0.0), (100.0, 100.0)),
        turn_cost=tc,
        time_limit=20.0,
    )


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps())
def test_random_maps_valid_bounded_locally_minimal_deterministic(prob: Problem) -> None:
    res = plan_optimal(prob)
    if not res.found:
        # Only proofs or an honest failure; a proof must come with named obstacles.
        if res.status is PlanStatus.NO_PATH:
            assert "obstacle" in res.reason
        return
    path = res.waypoints
    assert path[0] == prob.start and path[-1] == prob.goal
    assert valid(prob, path)
    assert res.cost >= res.lower_bound - 1e-9
    if res.turns <= 1:
        assert min_turns_2d(prob) <= res.turns
    # Removing any vertex makes the path invalid or does not lower the cost.
    for i in range(1, len(path) - 1):
        shorter = path[:i] + path[i + 1 :]
        if valid(prob, shorter):
            assert path_cost(shorter, prob.turn_cost) >= res.cost - 1e-9
    again = plan_optimal(prob)
    if PlanStatus.TIMEOUT not in (res.status, again.status):  # effort is work-bounded
        assert again.waypoints == res.waypoints


# ------------------------------------------------------------------ tangent-line (chord) search


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps())
def test_chord_search_paths_are_valid_and_respect_the_bound(prob: Problem) -> None:
    obs = Obstacles.from_problem(prob)
    s, g = np.array(prob.start), np.array(prob.goal)
    path = chord_search(
        obs,
        s,
        g,
        prob.turn_cost,
        np.arange(obs.n),
        math.inf,
        time.monotonic() + 20.0,
        max_pops=800,
    )
    if path is None:
        return
    wps = tuple(tuple(float(v) for v in p) for p in path)
    assert wps[0] == prob.start and wps[-1] == prob.goal
    assert valid(prob, wps)
    ub = path_cost(wps, prob.turn_cost)
    # With the incumbent as upper bound, the search only ever returns something cheaper.
    again = chord_search(
        obs, s, g, prob.turn_cost, np.arange(obs.n), ub, time.monotonic() + 20.0, max_pops=800
    )
    assert (
        again is None
        or path_cost(tuple(tuple(float(v) for v in p) for p in again), prob.turn_cost) < ub
    )
