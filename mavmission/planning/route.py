"""Routes: several stops in order (start, via points, goal, and home again), leg by leg.

Each leg is its own :class:`Problem` (the map's obstacles, the leg's two stops) planned with
the selected algorithm and re-checked by :func:`~mavmission.planning.dispatch.plan`; the
legs are joined at the stops. A stop is a vertex of the joined path, so it counts as a turn
like any interior vertex: the route's cost is the sum of the legs' costs plus
``turn_cost`` per inner stop, and so is its certified lower bound (any route through the
stops in order is a chain of legs, each at least its leg's bound).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from mavmission.planning.dispatch import plan
from mavmission.planning.problem import PlanResult, PlanStatus, Point, Problem

__all__ = ["Leg", "Route", "plan_route"]


@dataclass(frozen=True)
class Leg:
    """One leg of a route: from one stop to the next, with the planner's answer."""

    index: int
    source: str
    target: str
    result: PlanResult

    @property
    def name(self) -> str:
        """How messages name it: ``leg 2 (via[1] -> via[2])``."""
        return f"leg {self.index} ({self.source} -> {self.target})"

    def to_json(self) -> dict[str, Any]:
        r = self.result
        out: dict[str, Any] = {"leg": self.index, "from": self.source, "to": self.target}
        if not r.found:
            out.update(r.to_json())
            return out
        out.update(
            {
                "path": [list(p) for p in r.waypoints],
                "length": r.length,
                "turns": r.turns,
                "cost": r.cost,
                "lower_bound": r.lower_bound if math.isfinite(r.lower_bound) else None,
                "status": r.status.value,
                "time_s": round(r.time_s, 4),
            }
        )
        return out


@dataclass(frozen=True)
class Route:
    """The joined route (``result``, a plain :class:`PlanResult`) and its legs."""

    result: PlanResult
    legs: tuple[Leg, ...]
    #: Things the pilot should know, e.g. a stop whose bend exceeds ``max_turn_deg``.
    warnings: tuple[str, ...] = ()

    @property
    def failed(self) -> Leg | None:
        """The first leg without a path, if any."""
        return next((leg for leg in self.legs if not leg.result.found), None)


def plan_route(
    problem: Problem,
    stops: Sequence[tuple[str, Sequence[float]]],
    algorithm: str = "optimal",
) -> Route:
    """Plan ``problem``'s obstacles through ``stops`` (name, point) in order.

    ``problem.start`` and ``goal`` are ignored: each leg gets its own. Planning stops at the
    first leg without a path; the route's ``result`` then has no waypoints and its
    ``reason`` names the leg (``leg 2 (via[1] -> via[2]): ...``). ``time_limit`` applies to
    each leg.
    """
    if len(stops) < 2:
        raise ValueError(f"a route needs at least two stops, got {len(stops)}")
    legs: list[Leg] = []
    for i, ((src, a), (dst, b)) in enumerate(itertools.pairwise(stops)):
        leg_problem = dataclasses.replace(problem, start=_point(a), goal=_point(b))
        legs.append(Leg(i, src, dst, plan(leg_problem, algorithm)))
        if not legs[-1].result.found:
            break
    return Route(_joined(problem, legs, len(stops) - 1), tuple(legs), _bends(problem, legs))


def _bends(problem: Problem, legs: list[Leg]) -> tuple[str, ...]:
    """A stop is where two independently planned legs meet: the heading change there is
    not limited by ``max_turn_deg``, so say where it is exceeded."""
    limit = problem.max_turn_deg
    if limit is None or any(not leg.result.found for leg in legs):
        return ()
    out = []
    for before, after in itertools.pairwise(legs):
        a, b = before.result.waypoints[-2], before.result.waypoints[-1]
        c = after.result.waypoints[1]
        angle = _heading_change_deg(a, b, c)
        if angle > limit + 1e-6:
            out.append(
                f"the route turns {angle:.1f} deg at {before.target} (between {before.name} and "
                f"{after.name}), more than max_turn_deg {limit:g}"
            )
    return tuple(out)


def _heading_change_deg(a: Sequence[float], b: Sequence[float], c: Sequence[float]) -> float:
    u = [q - p for p, q in zip(a, b, strict=True)]
    v = [q - p for p, q in zip(b, c, strict=True)]
    nu, nv = math.hypot(*u), math.hypot(*v)
    if nu == 0.0 or nv == 0.0:
        return 0.0
    cos = sum(x * y for x, y in zip(u, v, strict=True)) / (nu * nv)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def _point(p: Sequence[float]) -> Point:
    return tuple(float(v) for v in p)


def _joined(problem: Problem, legs: list[Leg], n_legs: int) -> PlanResult:
    results = [leg.result for leg in legs]
    algorithm = results[0].algorithm
    time_s = sum(r.time_s for r in results)
    stats: dict[str, Any] = {"legs": n_legs}
    if len(legs) == 1 and n_legs == 1:
        return results[0]
    failed = next((leg for leg in legs if not leg.result.found), None)
    if failed is not None:
        return dataclasses.replace(
            failed.result,
            time_s=time_s,
            reason=f"{failed.name}: {failed.result.reason or failed.result.status.value}",
            stats=stats,
        )
    waypoints: list[Point] = list(results[0].waypoints)
    for r in results[1:]:
        waypoints.extend(r.waypoints[1:])
    inner_stops = n_legs - 1
    bound = sum(r.lower_bound for r in results) + problem.turn_cost * inner_stops
    statuses = {r.status for r in results}
    status = PlanStatus.SOLVED if statuses == {PlanStatus.SOLVED} else PlanStatus.TIMEOUT
    return PlanResult(
        algorithm=algorithm,
        status=status,
        waypoints=tuple(waypoints),
        lower_bound=bound,
        time_s=time_s,
        reason="; ".join(f"{leg.name}: {leg.result.reason}" for leg in legs if leg.result.reason),
        complete=all(r.complete for r in results),
        turn_cost=results[0].turn_cost,
        stats=stats,
    )
