"""The scipy-free neighbour queries give scipy's answers, in scipy's order.

Below ``SMALL_N`` points the planner answers pairs, ball queries, components and
breadth-first order itself (planning/neighbours.py); above it scipy does. A map must plan
the same either side of the threshold, so each brute-force answer is compared with scipy's
on the same input.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mavmission.planning.neighbours as nb

coords = st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 1))  # ties on purpose


def point_sets(dim: int) -> st.SearchStrategy[np.ndarray]:
    return st.lists(st.tuples(*[coords] * dim), min_size=0, max_size=60).map(
        lambda pts: np.array(pts, dtype=float).reshape(-1, dim)
    )


def both_ways(monkeypatch: pytest.MonkeyPatch, build):  # type: ignore[no-untyped-def]
    threshold = nb.SMALL_N
    ours = build()
    monkeypatch.setattr(nb, "SMALL_N", -1)
    theirs = build()
    monkeypatch.setattr(nb, "SMALL_N", threshold)
    return ours, theirs


@settings(max_examples=150, deadline=None)
@given(st.sampled_from([2, 3]).flatmap(point_sets), st.floats(0.0, 30.0))
def test_pairs_match_scipy(points: np.ndarray, r: float) -> None:
    with pytest.MonkeyPatch.context() as mp:
        ours, theirs = both_ways(mp, lambda: nb.PointIndex(points).query_pairs(r))
    assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs)


@settings(max_examples=100, deadline=None)
@given(point_sets(2), st.tuples(coords, coords), st.floats(0.0, 30.0))
def test_ball_queries_match_scipy(points: np.ndarray, x: tuple[float, float], r: float) -> None:
    if len(points) == 0:
        return
    with pytest.MonkeyPatch.context() as mp:
        ours, theirs = both_ways(mp, lambda: nb.PointIndex(points).query_ball_point(np.array(x), r))
    assert ours == theirs


@settings(max_examples=100, deadline=None)
@given(point_sets(2), st.floats(0.0, 25.0), st.integers(0, 59))
def test_components_and_breadth_first_order_match_scipy(
    points: np.ndarray, r: float, root: int
) -> None:
    n = len(points)
    if n == 0:
        return
    pairs = nb.PointIndex(points).query_pairs(r)
    with pytest.MonkeyPatch.context() as mp:
        ours, theirs = both_ways(mp, lambda: nb.components(n, pairs))
        assert np.array_equal(ours, theirs)
        (o_order, o_pred), (t_order, t_pred) = both_ways(
            mp, lambda: nb.Graph(n, pairs[:, 0], pairs[:, 1]).bfs(root % n)
        )
    assert np.array_equal(o_order, t_order) and np.array_equal(o_pred, t_pred)


def test_the_sweep_finds_every_pair_among_a_thousand_points() -> None:
    rng = np.random.default_rng(7)
    points = rng.uniform(0, 100, (1000, 2))
    pairs = nb.PointIndex(points).query_pairs(3.0)
    d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    assert len(pairs) and (d <= 3.0).all()
    everything = {
        (i, j)
        for i in range(1000)
        for j in range(i + 1, 1000)
        if np.hypot(*(points[i] - points[j])) <= 3.0
    }
    assert {tuple(p) for p in pairs.tolist()} == everything


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 25).flatmap(
        lambda r: st.integers(1, 25).flatmap(
            lambda c: st.tuples(
                st.lists(st.booleans(), min_size=r * c, max_size=r * c).map(
                    lambda v: np.array(v, bool).reshape(r, c)
                ),
                st.integers(0, r - 1),
                st.integers(0, c - 1),
            )
        )
    )
)
def test_grid_component_and_dilation_are_ndimage_s(case: tuple[np.ndarray, int, int]) -> None:
    from scipy import ndimage

    free, i, j = case
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), int))
    want = labels == labels[i, j] if free[i, j] else np.zeros_like(free)
    assert np.array_equal(nb.grid_component(free, (i, j)), want)
    grown = ndimage.binary_dilation(want, structure=np.ones((3, 3), bool))
    assert np.array_equal(nb.dilate8(want), grown)
