"""Ray fans, the fan search's eyes: every free distance exact against brute-force ray casting."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavmission.planning.problem import Problem
from mavmission.planning.spatial import Obstacles


def brute_free(q: np.ndarray, d: np.ndarray, c: np.ndarray, r: np.ndarray) -> float:
    """Distance from ``q`` along unit ``d`` to the first disc or the 100 m square's edge."""
    if np.any(np.hypot(*(c - q).T) < r):
        return 0.0
    best = math.inf
    with np.errstate(over="ignore"):  # an all-but-parallel edge is infinitely far
        for ax in range(2):
            if d[ax] > 0:
                best = min(best, (100.0 - q[ax]) / d[ax])
            elif d[ax] < 0:
                best = min(best, (0.0 - q[ax]) / d[ax])
    for cj, rj in zip(c, r, strict=True):
        w = cj - q
        along = float(w @ d)
        perp2 = float(w @ w) - along * along
        if perp2 < rj * rj:
            hit = along - math.sqrt(rj * rj - perp2)
            if along + math.sqrt(rj * rj - perp2) > 0:
                best = min(best, max(0.0, hit))
    return max(0.0, best)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 2**31 - 1),
    st.integers(1, 400),
    st.integers(8, 90),
    st.floats(0.0, 1.0),
)
def test_fans_match_brute_force_ray_casting(seed: int, n: int, k: int, phase: float) -> None:
    # Many discs at every distance, so the near-first order and both exact skips (a disc no
    # ray reaches any more, a shadow whose rays all stop short) are exercised.
    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 100, size=(n, 2))
    r = rng.uniform(0.2, 4.0, size=n)
    prob = Problem(
        start=(1.0, 1.0), goal=(99.0, 99.0), centers=c, radii=r, bounds=((0, 0), (100, 100))
    )
    obs = Obstacles.from_problem(prob)
    qs = rng.uniform(0, 100, size=(5, 2))
    step = 2 * math.pi / k
    dirs, free = obs.fans(qs, k, phase=phase * step)
    for i, q in enumerate(qs):
        for j in range(k):
            want = brute_free(q, dirs[j], obs.c, obs.r)
            assert abs(free[i, j] - want) <= 1e-9 * max(1.0, want), (i, j, free[i, j], want)


def test_a_ray_all_but_parallel_to_a_bound_overflows_to_infinity_quietly() -> None:
    # Found by the property test on a clean CI run: a phase of 2.2e-308 makes one direction's
    # component denormal, and slack / speed overflowed with a RuntimeWarning.
    prob = Problem(
        start=(1.0, 1.0),
        goal=(99.0, 99.0),
        centers=np.array([[50.0, 50.0]]),
        radii=np.array([1.0]),
        bounds=((0, 0), (100, 100)),
    )
    obs = Obstacles.from_problem(prob)
    qs = np.array([[1.65276355, 81.32702392], [0.27385002, 85.74042766]])
    dirs, free = obs.fans(qs, 8, phase=2.2250738585072014e-308)
    for i, q in enumerate(qs):
        for j in range(8):
            assert abs(free[i, j] - brute_free(q, dirs[j], obs.c, obs.r)) <= 1e-9
