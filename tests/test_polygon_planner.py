"""The optimal planner on polygon maps: valid paths, an exact bound, proofs that name names."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.planning import polyworld
from mavmission.planning.dispatch import plan
from mavmission.planning.polybound import poly_length_bound, poly_min_turns
from mavmission.planning.polyworld import PolyWorld, _capsule_intervals
from mavmission.planning.problem import PlanStatus, Problem
from mavmission.world.mapfile import parse_map


def problem(body: str, start: str = "[-10, 1.4]", goal: str = "[10, 1.4]") -> Problem:
    text = (
        "version: 1\norigin: {lat: 47.4, lon: 8.5, alt: 400}\n"
        f"start: {start}\ngoal: {goal}\naltitude: 30\nsafety_margin: 0.5\n" + body
    )
    return Problem.from_map(parse_map(text, "m.yaml"))


SQUARE = "  - {polygon: [[-1, -1], [1, -1], [1, 1], [-1, 1]], name: block}\n"


def test_the_bound_is_the_exact_shortest_path_around_rounded_corners() -> None:
    result = plan(problem("obstacles:\n" + SQUARE))
    assert result.status is PlanStatus.SOLVED and result.turns >= 1
    # Tangent from the start to the corner disc at (-1, 1), along the top, and down again.
    d = math.hypot(9.0, 0.4)
    beta = math.atan2(-0.4, 9.0) + math.asin(0.5 / d)
    exact = 2 * (math.sqrt(d * d - 0.25) + 0.5 * beta) + 2.0
    assert result.stats["length_bound"] == pytest.approx(exact, abs=1e-6)
    assert result.lower_bound == pytest.approx(exact + 10.0, abs=1e-6)
    assert result.cost >= result.lower_bound
    assert result.cost < exact + 10.0 + 0.01  # one corner just above the rounded top


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.floats(1.0, 20.0))
def test_the_bound_is_exact_along_an_edge_at_any_rotation(theta: float, h: float) -> None:
    # The shortest path runs along the block's top edge, a leg that leaves and arrives on
    # the edges of the corner discs' normal cones: rounding must never drop it (the bound
    # would then be longer than the shortest path).
    c, s = math.cos(theta), math.sin(theta)

    def rot(x: float, y: float) -> list[float]:
        return [round(c * x - s * y, 12), round(s * x + c * y, 12)]

    ring = [rot(-h, -1), rot(h, -1), rot(h, 1), rot(-h, 1)]
    prob = problem(
        f"obstacles:\n  - {{polygon: {ring}}}\n", str(rot(-h - 9, 1.4)), str(rot(h + 9, 1.4))
    )
    world = PolyWorld(prob)
    lb = poly_length_bound(
        world, np.asarray(prob.start), np.asarray(prob.goal), time.monotonic() + 30
    )
    d = math.hypot(9.0, 0.4)
    beta = math.atan2(-0.4, 9.0) + math.asin(0.5 / d)
    exact = 2 * (math.sqrt(d * d - 0.25) + 0.5 * beta) + 2.0 * h
    assert lb.exact
    assert lb.length == pytest.approx(exact, abs=1e-6)


def test_paths_are_valid_around_concave_walls_circles_and_corridors() -> None:
    body = (
        "obstacles:\n"
        "  - {polygon: [[2, -6], [6, -6], [6, 6], [2, 6], [2, 5], [5, 5], [5, -5], [2, -5]]}\n"
        "  - {center: [-4, 0], radius: 1.5}\n"
        "  - {polygon: [[-2, 3], [0, 3], [-1, 6]], name: tent}\n"
    )
    p = problem(body, start="[-9, 0.3]", goal="[3.5, 0]")
    result = plan(p)
    assert result.found and p.check(result.waypoints).ok
    assert result.lower_bound <= result.cost + 1e-9


def test_a_goal_enclosed_by_overlapping_polygons_is_proved_fast_and_named() -> None:
    ring = (
        "obstacles:\n"
        "  - {polygon: [[-3, -3], [3, -3], [3, -2], [-3, -2]], name: south}\n"
        "  - {polygon: [[2, -3], [3, -3], [3, 3], [2, 3]], name: east}\n"
        "  - {polygon: [[-3, 2], [3, 2], [3, 3], [-3, 3]], name: north}\n"
        "  - {polygon: [[-3, -3], [-2, -3], [-2, 3], [-3, 3]], name: west}\n"
        "  - {polygon: [[-9, 5], [-8, 5], [-8, 6]], name: elsewhere}\n"
    )
    t0 = time.monotonic()
    result = plan(problem(ring, start="[-10, 0]", goal="[0, 0]"))
    assert time.monotonic() - t0 < 1.0
    assert result.status is PlanStatus.NO_PATH
    for name in ("south", "east", "north", "west"):
        assert f"'{name}'" in result.reason
    assert "elsewhere" not in result.reason and result.reason.startswith("goal is enclosed")


def test_a_goal_cut_off_by_the_workspace_is_proved() -> None:
    # Two rooms joined by a neck 0.8 m wide: narrower than twice the inflation.
    ring = (
        "[[-12, -5], [-1, -5], [-1, -0.4], [1, -0.4], [1, -5], [12, -5], [12, 5], [1, 5], "
        "[1, 0.4], [-1, 0.4], [-1, 5], [-12, 5]]"
    )
    result = plan(problem(f"bounds: {{polygon: {ring}}}\nobstacles: []\n", goal="[10, 1.4]"))
    assert result.status is PlanStatus.NO_PATH and "workspace" in result.reason


def test_a_concave_workspace_is_respected() -> None:
    ring = "[[-12, -5], [12, -5], [12, 5], [2, 5], [2, -2], [-2, -2], [-2, 5], [-12, 5]]"
    p = problem(f"bounds: {{polygon: {ring}}}\nobstacles: []\n")
    result = plan(p)
    assert result.found and p.check(result.waypoints).ok and result.turns >= 1
    # The path dips under the notch, keeping the inflation from it.
    assert min(y for _, y in result.waypoints) <= -2.5 + 1e-6


def test_a_corridor_is_planned_around() -> None:
    from mavmission.world.obstacles import Corridor

    p = problem("obstacles: []\n")
    wall = np.array([[0.0, -8.0], [0.0, 8.0]])
    p = Problem(
        start=p.start,
        goal=p.goal,
        centers=p.centers,
        radii=p.radii,
        corridors=(wall,),
        corridor_widths=np.array([0.3 + 0.5]),
        inflation=0.5,
        corridor_labels=(Corridor(0, ((0, -8), (0, 8)), 0.3).label,),
    )
    result = plan(p)
    assert result.found and p.check(result.waypoints).ok
    assert max(abs(y) for _, y in result.waypoints) >= 8.8 - 1e-6


def test_world_segment_queries_agree_with_the_checker() -> None:
    body = "obstacles:\n" + SQUARE + "  - {center: [4, 3], radius: 1}\n"
    p = problem(body)
    world = PolyWorld(p)
    rng = np.random.default_rng(7)
    a = rng.uniform(world.search_lo, world.search_hi, (400, 2))
    outside = np.array([p.check([tuple(x), tuple(x)]).ok for x in a])
    a = a[outside]
    b = np.clip(a + rng.uniform(-6, 6, a.shape), world.search_lo, world.search_hi)
    expect = np.array([p.check([tuple(x), tuple(y)]).ok for x, y in zip(a, b, strict=True)])
    # The world adds its 1e-6 m planning margin: it may refuse what the checker just allows.
    got = world.segments_free(a, b)
    assert not np.any(got & ~expect)
    assert np.mean(got == expect) > 0.99


def test_low_buildings_do_not_block_at_flight_altitude() -> None:
    body = "obstacles:\n  - {polygon: [[-1, -1], [1, -1], [1, 3], [-1, 3]], height: 12}\n"
    p = problem(body)
    assert not p.polygons and p.dropped.startswith("1 obstacle lower")
    assert plan(p).turns == 0


def test_the_grid_fallback_finds_a_valid_path_through_free_cells() -> None:
    from mavmission.planning.polyplan import _grid_path

    body = (
        "obstacles:\n"
        "  - {polygon: [[2, -6], [6, -6], [6, 6], [2, 6], [2, 5], [5, 5], [5, -5], [2, -5]]}\n"
        + SQUARE
    )
    p = problem(body, start="[-9, 0.3]", goal="[9, 0]")
    world = PolyWorld(p)
    path = _grid_path(world, np.asarray(p.start), np.asarray(p.goal), cells=200)
    assert path is not None and p.check([tuple(q) for q in path]).ok
    # A goal sealed inside the walls has no free-cell path.
    sealed = problem(
        "obstacles:\n  - {polygon: [[2, -6], [6, -6], [6, 6], [2, 6]]}\n"
        "  - {polygon: [[9, -6], [12, -6], [12, 6], [9, 6]]}\n"
        "  - {polygon: [[5, 5], [10, 5], [10, 6], [5, 6]]}\n"
        "  - {polygon: [[5, -6], [10, -6], [10, -5], [5, -5]]}\n",
        start="[-9, 0.3]",
        goal="[7.5, 0]",
    )
    assert _grid_path(PolyWorld(sealed), np.asarray(sealed.start), np.asarray(sealed.goal)) is None


def test_zero_inflation_goes_around_a_polygon_touching_it() -> None:
    text = (
        "version: 1\norigin: {lat: 47.4, lon: 8.5, alt: 400}\nstart: [-10, 1.4]\n"
        "goal: [10, 1.4]\naltitude: 30\nobstacles:\n"
        "  - {polygon: [[-1, -1], [1, -1], [1, 3], [-1, 3]]}\n"
    )
    p = Problem.from_map(parse_map(text, "m.yaml"))
    result = plan(p)
    assert result.status is PlanStatus.SOLVED and p.check(result.waypoints).ok
    # Over the corners (-1, 3) and (1, 3): two tangents and the top edge.
    exact = 2 * math.hypot(9.0, 1.6) + 2.0
    assert result.stats["length_bound"] == pytest.approx(exact, abs=1e-6)


SEEDS = st.integers(0, 2**32 - 1)


def rock_shapes(largest: float = 9.0) -> st.SearchStrategy[list[tuple[float, float, float, int]]]:
    """Up to 25 regular polygons (centre, size, sides) around the origin."""
    return st.lists(
        st.tuples(
            st.floats(-40, 40), st.floats(-40, 40), st.floats(0.2, largest), st.integers(3, 7)
        ),
        min_size=1,
        max_size=25,
    )


def _rocks(shapes: list[tuple[float, float, float, int]]) -> Problem:
    lines = []
    for x, y, size, sides in shapes:
        ring = [
            [
                round(x + size * math.cos(2 * math.pi * k / sides), 3),
                round(y + size * math.sin(2 * math.pi * k / sides), 3),
            ]
            for k in range(sides)
        ]
        lines.append(f"  - {{polygon: {ring}}}\n")
    return problem("obstacles:\n" + "".join(lines), "[-60, -60]", "[60, 60]")


@settings(max_examples=60, deadline=None)
@given(
    rock_shapes(),
    SEEDS,
)
def test_the_ray_walk_finds_the_first_capsule_a_brute_force_finds(
    shapes: list[tuple[float, float, float, int]], seed: int
) -> None:
    # free_length walks the grid a few cells per round; every capsule tried against every
    # ray must give the same first hit, to the bit.
    world = PolyWorld(_rocks(shapes))
    rng = np.random.default_rng(seed)
    p = rng.uniform(world.search_lo, world.search_hi, (200, 2))
    ang = rng.uniform(0, 2 * math.pi, 200)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    cap = rng.choice([np.inf, 3.0, 30.0], 200)
    got = world.free_length(p, u, cap)
    # A few rays at a time take the plain-Python walk: the same answers.
    few = np.concatenate(
        [world.free_length(p[k : k + 5], u[k : k + 5], cap[k : k + 5]) for k in range(0, 200, 5)]
    )
    assert np.array_equal(few, got)
    want = np.minimum(cap, world._box_exit(p, u))
    for k in range(200):
        n = world.n
        lo, hi = _capsule_intervals(
            np.repeat(p[k : k + 1], n, 0),
            np.repeat(u[k : k + 1], n, 0),
            world.a,
            world.e,
            world.length,
            world.rho,
        )
        hit = (hi > 0) & (lo < want[k])
        if hit.any():
            want[k] = min(want[k], float(np.maximum(lo[hit], 0.0).min()))
    assert np.array_equal(got, want)
    # Many rays are walked in chunks: the same answers.
    monkey = pytest.MonkeyPatch()
    monkey.setattr(polyworld, "RAY_CHUNK", 7)
    try:
        assert np.array_equal(world.free_length(p, u, cap), got)
    finally:
        monkey.undo()


@settings(max_examples=60, deadline=None)
@given(
    rock_shapes(),
    SEEDS,
    st.floats(0.01, 20.0),
)
def test_the_local_check_of_a_vertex_move_agrees_with_the_full_check(
    shapes: list[tuple[float, float, float, int]], seed: int, step: float
) -> None:
    # The polish moves a vertex by at most a step, after its neighbours moved by at most two:
    # checked against only the capsules near the old legs, every answer is the full one.
    world = PolyWorld(_rocks(shapes))
    rng = np.random.default_rng(seed)
    legs = rng.uniform(world.search_lo, world.search_hi, (3, 2))
    check = world.near(legs, 3 * step)

    def within(c: np.ndarray, r: float, n: int) -> np.ndarray:
        ang = rng.uniform(0, 2 * math.pi, n)
        radius = r * np.sqrt(rng.uniform(0, 1, n))
        return np.asarray(c + radius[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1))

    a = within(legs[0], 2 * step, 40)
    w = within(legs[1], 3 * step, 40)
    b = within(legs[2], 2 * step, 40)
    starts = np.vstack([a, w])
    ends = np.vstack([w, b])
    assert np.array_equal(check(starts, ends), world.segments_free(starts, ends))


@settings(max_examples=40, deadline=None)
@given(
    rock_shapes(20.0),
    SEEDS,
)
def test_two_turns_are_proved_only_where_no_point_sees_both_ends(
    shapes: list[tuple[float, float, float, int]], seed: int
) -> None:
    # Judged by the independent checker: where the proof says 2, no corner point makes a
    # valid one-turn path; where it says 0, the straight line is valid.
    prob = _rocks(shapes)
    world = PolyWorld(prob)
    s, g = np.asarray(prob.start, float), np.asarray(prob.goal, float)
    turns = poly_min_turns(world, s, g)
    if turns == 0:
        assert prob.check([tuple(s), tuple(g)]).ok
    if turns == 2:
        rng = np.random.default_rng(seed)
        for x in rng.uniform(world.search_lo, world.search_hi, (150, 2)):
            assert not prob.check([tuple(s), tuple(x), tuple(g)]).ok


def test_a_start_inside_a_cup_needs_two_turns_in_the_bound() -> None:
    # A cup around the start opening away from the goal: out, around, and in again.
    body = """obstacles:
  - {polygon: [[-20, -10], [-4, -10], [-4, 10], [-20, 10], [-20, 8], [-6, 8], [-6, -8], [-20, -8]]}
"""
    prob = problem(body, "[-10, 0]", "[20, 0]")
    world = PolyWorld(prob)
    assert poly_min_turns(world, np.array([-10.0, 0.0]), np.array([20.0, 0.0])) == 2
    result = plan(prob)
    assert result.status is PlanStatus.SOLVED
    assert result.stats["min_turns"] == 2
    assert result.lower_bound == pytest.approx(result.stats["length_bound"] + 2 * prob.turn_cost)
    assert result.cost >= result.lower_bound
