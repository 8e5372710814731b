"""The thesis method (``seed``): known answers, the refine decision, limits, and properties."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavmission.planning.geometry import check_path, path_cost, path_length
from mavmission.planning.problem import PlanResult, PlanStatus, Problem
from mavmission.planning.seed import direction_set, plan_seed, walk_rays


def make(
    start: Sequence[float],
    goal: Sequence[float],
    centers: Sequence[Sequence[float]],
    radii: Sequence[float],
    **kw: object,
) -> Problem:
    dim = len(start)
    return Problem(
        start=tuple(float(v) for v in start),
        goal=tuple(float(v) for v in goal),
        centers=np.array(centers, float).reshape(-1, dim),
        radii=np.array(radii, float),
        **kw,  # type: ignore[arg-type]
    )


def assert_valid(problem: Problem, result: PlanResult) -> None:
    assert result.found, result.reason
    assert result.waypoints[0] == problem.start
    assert result.waypoints[-1] == problem.goal
    check = check_path(
        result.waypoints,
        problem.centers,
        problem.radii,
        bounds=problem.bounds,
        z_limits=problem.z_limits,
    )
    assert check.ok, check.reason
    assert result.cost >= result.lower_bound - 1e-9


def max_heading_change_deg(path: Sequence[Sequence[float]]) -> float:
    worst = 0.0
    for a, b, c in zip(path, path[1:], path[2:], strict=False):
        u = np.subtract(b, a)
        v = np.subtract(c, b)
        cos = float(u @ v) / float(np.linalg.norm(u) * np.linalg.norm(v))
        worst = max(worst, math.degrees(math.acos(max(-1.0, min(1.0, cos)))))
    return worst


# --------------------------------------------------------------------------- known answers


def test_free_line_is_straight_with_zero_turns() -> None:
    problem = make((0, 0), (80, 60), [[50, 90]], [5])
    result = plan_seed(problem)
    assert result.status is PlanStatus.SOLVED and result.complete
    assert result.waypoints == ((0.0, 0.0), (80.0, 60.0))
    assert result.turns == 0
    assert math.isclose(result.cost, 100.0)
    assert math.isclose(result.lower_bound, 100.0)
    assert result.gap == 1.0


def test_no_obstacles_at_all() -> None:
    result = plan_seed(make((0, 0), (3, 4), [], []))
    assert result.waypoints == ((0.0, 0.0), (3.0, 4.0)) and result.cost == 5.0


def test_single_circle_across_the_line() -> None:
    # By hand: the best 1-turn path over (50, h) needs 50h / sqrt(2500 + h^2) >= 10, so
    # h = sqrt(250000 / 2400) and length 2 sqrt(2500 + h^2) = 102.06; cost 112.06. Any valid
    # path needs a turn, so the certified bound is 100 + 10.
    h2 = 250000.0 / 2400.0
    optimum = 2.0 * math.sqrt(2500.0 + h2) + 10.0
    problem = make((0, 0), (100, 0), [[50, 0]], [10])
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert result.status is PlanStatus.SOLVED and result.complete
    assert result.turns == 1
    assert optimum - 1e-6 <= result.cost <= optimum * 1.01
    assert math.isclose(result.lower_bound, 110.0)


def test_turning_point_is_closest_point_to_goal_on_its_ray() -> None:
    # Unrefined, the thesis rule puts the turning point where the tangent ray from the start
    # comes closest to the goal: the projection of the goal on that ray.
    problem = make((0, 0), (100, 0), [[50, 0]], [10])
    result = plan_seed(problem)
    alpha = math.asin(10.0 / 50.0)
    projection = 100.0 * math.cos(alpha)
    expected = projection + 100.0 * math.sin(alpha) + 10.0
    assert math.isclose(result.stats["unrefined_cost"], expected, rel_tol=1e-6)
    assert result.stats["refined"] is True
    assert result.cost < result.stats["unrefined_cost"]


def test_refined_two_turn_path_loses_to_one_turn_shorter_by_less_than_ten() -> None:
    # Two touching circles form a short wall. A 2-turn path hugging its top is shorter than
    # any 1-turn path (>= 103.28, by hand), but by less than the turn cost of 10, so the
    # thesis's cost rule must pick 1 turn (as in its figures 4.1/4.2: 139.5 beats 144.3).
    problem = make((0, 0), (100, 0), [[40, 0], [60, 0]], [10, 10])
    two_turn = ((0.0, 0.0), (38.6, 10.01), (61.4, 10.01), (100.0, 0.0))
    assert check_path(two_turn, problem.centers, problem.radii).ok
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert result.turns == 1
    assert path_length(two_turn) < result.length < path_length(two_turn) + 10.0
    assert result.cost < path_cost(two_turn, 10.0)


def test_refined_path_wins_when_it_saves_more_than_a_turn() -> None:
    # A big circle: the best unrefined path has 1 turn but a long detour; the refining step
    # finds a 2-turn path that is cheaper even with the extra turn cost, and keeps it.
    problem = make((0, 0), (100, 0), [[50, 0]], [40])
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert result.stats["refined"] is True
    assert result.turns == 2
    assert result.cost < result.stats["unrefined_cost"]
    # The best 1-turn path by hand: h = sqrt(4e6 / 900), length 2 sqrt(2500 + h^2).
    assert result.cost < 2.0 * math.sqrt(2500.0 + 4e6 / 900.0) + 10.0


def test_zero_turn_cost_still_valid() -> None:
    problem = make((0, 0), (100, 0), [[50, 0]], [10], turn_cost=0.0)
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert result.cost == result.length


# --------------------------------------------------------------------------- limits and flags


def enclosed_goal() -> Problem:
    """Goal inside a closed ring of overlapping circles: there is no path at all."""
    ang = np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
    ring = np.stack([70 + 15 * np.cos(ang), 50 + 15 * np.sin(ang)], axis=1)
    return make((10, 50), (70, 50), ring, [3.0] * 24, max_depth=2, ray_step_deg=20.0)


def test_finished_search_without_path_is_exhausted_not_no_path() -> None:
    result = plan_seed(enclosed_goal())
    assert result.status is PlanStatus.EXHAUSTED
    assert result.complete is True
    assert not result.found and result.waypoints == ()
    assert "not a proof" in result.reason
    assert result.lower_bound == 60.0 + 10.0
    assert result.stats["depth_limit_hits"] > 0


def test_depth_limit_stops_the_search() -> None:
    # A wall needs a turn; with no turning points allowed the search ends at once.
    problem = make((0, 0), (100, 0), [[50, 0]], [10], max_depth=0)
    result = plan_seed(problem)
    assert result.status is PlanStatus.EXHAUSTED and result.complete
    assert "0 turning points" in result.reason
    assert plan_seed(make((0, 0), (100, 0), [[50, 0]], [10], max_depth=1)).turns == 1


def test_time_budget_is_respected() -> None:
    rng = np.random.default_rng(7)
    centers = rng.uniform(5, 95, size=(400, 2))
    problem = make(
        (0, 0),
        (100, 100),
        centers,
        rng.uniform(0.5, 2.0, size=400),
        bounds=((-1.0, -1.0), (101.0, 101.0)),
        time_limit=0.4,
        max_depth=6,
        ray_step_deg=5.0,
    )
    result = plan_seed(problem)
    assert result.status is PlanStatus.TIMEOUT
    assert result.complete is False
    assert result.time_s < 0.4 + 0.6  # budget plus one expansion's worth on a busy machine
    if result.found:
        assert_valid(problem, result)


def test_start_inside_obstacle_is_no_path() -> None:
    result = plan_seed(make((50, 1), (100, 0), [[50, 0]], [10], labels=("obstacles[0] 'tower'",)))
    assert result.status is PlanStatus.NO_PATH
    assert "start" in result.reason and "'tower'" in result.reason


def test_bounds_are_respected() -> None:
    # The short way round (y > 0) is cut off by the bounds; the path must go below.
    problem = make((0, 0), (100, 0), [[50, 2]], [10], bounds=((-5.0, -40.0), (105.0, 5.0)))
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert all(p[1] <= 5.0 for p in result.waypoints)
    assert min(p[1] for p in result.waypoints) < -8.0


def test_max_turn_is_respected() -> None:
    problem = make((0, 0), (100, 0), [[50, 0]], [10], max_turn_deg=100.0)
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert max_heading_change_deg(result.waypoints) <= 100.0 + 1e-6


def test_deterministic() -> None:
    problem = make((0, 0), (100, 30), [[30, 10], [60, 20], [50, 40]], [8, 9, 6])
    first = plan_seed(problem)
    assert first.complete
    assert plan_seed(problem).waypoints == first.waypoints


# --------------------------------------------------------------------------- 3D


def test_sphere_across_the_line() -> None:
    problem = make((0, 0, 0), (100, 0, 0), [[50, 0, 0]], [10])
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert result.turns == 1
    # Same hand optimum as the circle (a plane through the axis), within 2 %.
    optimum = 2.0 * math.sqrt(2500.0 + 250000.0 / 2400.0) + 10.0
    assert optimum - 1e-6 <= result.cost <= optimum * 1.02


def test_sphere_with_altitude_limits() -> None:
    problem = make((0, 0, 0), (100, 0, 0), [[50, 0, 0]], [10], z_limits=(-3.0, 3.0))
    result = plan_seed(problem)
    assert_valid(problem, result)
    assert all(-3.0 <= p[2] <= 3.0 for p in result.waypoints)


def test_3d_free_line() -> None:
    result = plan_seed(make((0, 0, 0), (10, 10, 10), [[50, 50, 50]], [5]))
    assert result.turns == 0 and math.isclose(result.cost, math.sqrt(300))


# --------------------------------------------------------------------------- ray primitives


def test_direction_sets() -> None:
    d2 = direction_set(2, 10.0, np.array([1.0, 1.0]))
    assert d2.shape == (36, 2)
    assert np.allclose(d2[0], [math.sqrt(0.5), math.sqrt(0.5)])
    d3 = direction_set(3, 10.0, np.array([0.0, 0.0, 2.0]))
    assert np.allclose(np.linalg.norm(d3, axis=1), 1.0)
    assert np.allclose(d3[0], [0, 0, 1])
    # Mean nearest-neighbour spacing is about the step.
    cos = d3[1:] @ d3[1:].T
    np.fill_diagonal(cos, -1.0)
    spacing = np.degrees(np.arccos(cos.max(axis=1))).mean()
    assert 7.0 < spacing < 13.0


def test_walk_rays_stops_at_first_obstacle_and_box() -> None:
    centers = np.array([[10.0, 0.0], [30.0, 0.0], [0.0, 10.0]])
    radii = np.array([2.0, 2.0, 1.0])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    lo, hi = np.array([-5.0, -50.0]), np.array([50.0, 50.0])
    t = walk_rays(centers, radii, np.zeros(2), dirs, lo, hi)
    assert np.allclose(t, [8.0, 9.0, 5.0, 50.0], atol=1e-5)
    assert np.all(t[:2] < [8.0, 9.0])  # stops before the margin, never inside


# --------------------------------------------------------------------------- properties


@st.composite
def small_maps(draw: st.DrawFn) -> Problem:
    n = draw(st.integers(0, 6))
    xs = draw(st.lists(st.floats(15, 85), min_size=n, max_size=n))
    ys = draw(st.lists(st.floats(0, 100), min_size=n, max_size=n))
    rs = draw(st.lists(st.floats(2, 15), min_size=n, max_size=n))
    centers = np.array([xs, ys], float).T.reshape(-1, 2)
    radii = np.array(rs, float)
    start, goal = (2.0, 50.0), (98.0, 50.0)
    for p in (start, goal):
        if n:
            # keep the endpoints outside every circle (as the map loader does)
            radii = np.minimum(radii, np.linalg.norm(centers - p, axis=1) - 0.5)
    return Problem(
        start=start,
        goal=goal,
        centers=centers,
        radii=np.maximum(radii, 0.1),
        bounds=((0.0, 0.0), (100.0, 100.0)),
        max_depth=2,
        ray_step_deg=20.0,
        time_limit=2.0,
    )


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_maps())
def test_every_path_valid_and_above_lower_bound(problem: Problem) -> None:
    result = plan_seed(problem)
    assert result.status in (PlanStatus.SOLVED, PlanStatus.EXHAUSTED, PlanStatus.TIMEOUT)
    if result.found:
        assert_valid(problem, result)
        assert math.isclose(result.cost, path_cost(result.waypoints, problem.turn_cost))
    if result.complete:
        again = plan_seed(problem)
        assert again.waypoints == result.waypoints
        assert again.status is result.status


def test_start_equals_goal() -> None:
    result = plan_seed(make((5, 5), (5, 5), [[50, 0]], [10]))
    assert result.found and result.cost == 0.0 and result.turns == 0


def test_tiny_ray_step_is_bounded() -> None:
    assert len(direction_set(2, 1e-6)) == 20_000
    assert len(direction_set(3, 1e-3)) == 20_000


@st.composite
def small_maps_3d(draw: st.DrawFn) -> Problem:
    n = draw(st.integers(1, 5))
    coords = st.lists(st.floats(20, 80), min_size=3, max_size=3)
    centers = np.array(draw(st.lists(coords, min_size=n, max_size=n)), float)
    radii = np.array(draw(st.lists(st.floats(3, 15), min_size=n, max_size=n)), float)
    start, goal = (5.0, 50.0, 50.0), (95.0, 50.0, 50.0)
    for p in (start, goal):
        radii = np.minimum(radii, np.linalg.norm(centers - p, axis=1) - 0.5)
    return Problem(
        start=start,
        goal=goal,
        centers=centers,
        radii=np.maximum(radii, 0.1),
        bounds=((0.0, 0.0, 0.0), (100.0, 100.0, 100.0)),
        z_limits=(10.0, 90.0),
        max_depth=1,
        ray_step_deg=30.0,
        time_limit=2.0,
    )


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_maps_3d())
def test_every_3d_path_valid_and_above_lower_bound(problem: Problem) -> None:
    result = plan_seed(problem)
    if result.found:
        assert_valid(problem, result)
    else:
        assert result.status in (PlanStatus.EXHAUSTED, PlanStatus.TIMEOUT)
