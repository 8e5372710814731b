"""Planner dispatch: one entry point for every algorithm, and the last line of defence.

Whatever an algorithm returns, :func:`plan` re-checks the path with the independent checker
(:func:`mavmission.planning.geometry.check_path`) and the heading-change limit; an invalid path is
never handed on, it becomes a "no path" result that says why.
"""

from __future__ import annotations

import dataclasses
import math
import time

from mavmission.errors import InputError
from mavmission.planning.problem import PlanResult, PlanStatus, Problem

__all__ = ["ALGORITHMS", "plan"]

ALGORITHMS = ("optimal", "seed")


def plan(problem: Problem, algorithm: str = "optimal") -> PlanResult:
    """Plan a path for ``problem`` with ``algorithm`` ("optimal" or "seed")."""
    t0 = time.monotonic()
    if algorithm == "optimal":
        from mavmission.planning.optimal import plan_optimal

        result = plan_optimal(problem)
    elif algorithm == "seed":
        if problem.turn_radius:
            raise InputError(
                f"the seed algorithm plans corners on the spot; vehicle.turn_radius "
                f"({problem.turn_radius:g} m) needs --algorithm optimal"
            )
        from mavmission.planning.seed import plan_seed

        result = plan_seed(problem)
    else:
        raise InputError(
            f"unknown algorithm {algorithm!r}; expected one of {', '.join(ALGORITHMS)}"
        )
    if problem.turn_radius:
        result = dataclasses.replace(result, turn_radius=problem.turn_radius)
    return _verified(problem, result, time.monotonic() - t0)


def _verified(problem: Problem, result: PlanResult, elapsed: float) -> PlanResult:
    """Re-check the result independently; replace an invalid path by a no-path result."""
    if not result.found:
        return result
    wps = result.waypoints
    problems = []
    if tuple(wps[0]) != tuple(problem.start) or tuple(wps[-1]) != tuple(problem.goal):
        problems.append("path does not start at start and end at goal")
    check = problem.check(wps)
    if not check.ok:
        problems.append(check.reason)
    if problem.max_turn_deg is not None:
        from mavmission.planning.optimal import turn_angles_deg

        worst = max(turn_angles_deg(wps), default=0.0)
        if worst > problem.max_turn_deg + 1e-6:
            problems.append(
                f"heading change {worst:.1f} deg exceeds max_turn_deg {problem.max_turn_deg:g}"
            )
    if result.found and result.lower_bound > result.cost + 1e-6 and math.isfinite(result.cost):
        problems.append(f"lower bound {result.lower_bound:.3f} exceeds cost {result.cost:.3f}")
    if not problems:
        return result
    return dataclasses.replace(
        result,
        status=PlanStatus.EXHAUSTED,
        waypoints=(),
        complete=False,
        time_s=max(result.time_s, elapsed),
        reason=f"the {result.algorithm} planner's path was rejected: {'; '.join(problems)}",
    )
