"""Exact geometry shared by the planners and by the independent path checker.

Everything here works in local metres, in 2D or 3D alike (points are sequences of floats).
The checker is deliberately simple and independent of any planner: a path is valid only if
every segment keeps at least the inflated radius from every obstacle centre.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CHECK_SLACK_M",
    "PathCheck",
    "check_path",
    "path_cost",
    "path_length",
    "segment_point_distance",
    "segments_min_clearance",
]

#: Numerical slack the checker allows (metres). Planners keep a larger deliberate margin.
CHECK_SLACK_M = 1e-9


def segment_point_distance(a: Sequence[float], b: Sequence[float], p: Sequence[float]) -> float:
    """Distance from point ``p`` to the closed segment ``a``-``b``."""
    av, bv, pv = np.asarray(a, float), np.asarray(b, float), np.asarray(p, float)
    d = bv - av
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((pv - av) @ d) / dd))
    return float(np.linalg.norm(pv - (av + t * d)))


def segments_min_clearance(
    a: Sequence[float], b: Sequence[float], centers: np.ndarray, radii: np.ndarray
) -> tuple[float, int]:
    """Smallest ``distance - radius`` from segment a-b over all obstacles, and its index.

    Returns ``(inf, -1)`` when there are no obstacles.
    """
    if len(radii) == 0:
        return math.inf, -1
    av, bv = np.asarray(a, float), np.asarray(b, float)
    d = bv - av
    dd = float(d @ d)
    rel = centers - av
    t = np.zeros(len(radii)) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
    closest = av + t[:, None] * d
    gap = np.sqrt(((centers - closest) ** 2).sum(axis=1)) - radii
    i = int(np.argmin(gap))
    return float(gap[i]), i


def path_length(path: Sequence[Sequence[float]]) -> float:
    return float(sum(math.dist(p, q) for p, q in itertools.pairwise(path)))


def path_cost(path: Sequence[Sequence[float]], turn_cost: float) -> float:
    """``length + turn_cost × turns``, a turn being every interior vertex."""
    return path_length(path) + turn_cost * max(0, len(path) - 2)


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_path`: ``ok`` and, when not, which segment failed and why."""

    ok: bool
    reason: str = ""
    segment: int = -1
    obstacle: int = -1
    clearance: float = math.inf


def check_path(
    path: Sequence[Sequence[float]],
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    z_limits: tuple[float, float] | None = None,
    slack: float = CHECK_SLACK_M,
) -> PathCheck:
    """Independent validity check of a polyline against inflated circles or spheres."""
    if len(path) < 2:
        return PathCheck(False, "a path needs at least a start and a goal")
    best = math.inf
    for i, (a, b) in enumerate(itertools.pairwise(path)):
        for p in (a, b):
            if not all(math.isfinite(v) for v in p):
                return PathCheck(False, f"vertex {list(p)} is not finite", i)
            if bounds is not None and not all(
                lo - slack <= v <= hi + slack
                for v, lo, hi in zip(p, bounds[0], bounds[1], strict=True)
            ):
                return PathCheck(False, f"vertex {list(p)} is outside the bounds", i)
            if z_limits is not None and not z_limits[0] - slack <= p[2] <= z_limits[1] + slack:
                return PathCheck(False, f"vertex {list(p)} is outside the altitude limits", i)
        gap, j = segments_min_clearance(a, b, centers, radii)
        best = min(best, gap)
        if gap < -slack:
            return PathCheck(
                False, f"segment {i} passes {-gap:.3g} m inside obstacle {j}", i, j, gap
            )
    return PathCheck(True, clearance=best)
