"""Regenerate the generated example maps (dense field, trap, enclosed goal, sphere field).

Deterministic: ``python missions/make_examples.py`` rewrites the same files byte for byte.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

HERE = Path(__file__).parent
ORIGIN = "{lat: 47.397742, lon: 8.545594, alt: 488.0}"


def fmt(values: tuple[float, ...]) -> str:
    return "[" + ", ".join(f"{v:.2f}" for v in values) + "]"


def write(name: str, header: str, obstacles: list[tuple[tuple[float, ...], float]]) -> None:
    lines = [header.rstrip(), "obstacles:"]
    lines += [f"  - {{center: {fmt(c)}, radius: {r:.2f}}}" for c, r in obstacles]
    (HERE / name).write_text("\n".join(lines) + "\n")


def clear_of(p: tuple[float, ...], c: tuple[float, ...], r: float, gap: float) -> bool:
    return math.dist(p, c) > r + gap


def dense_field() -> None:
    rng = random.Random(1000)
    start, goal = (5.0, 5.0), (395.0, 295.0)
    obstacles: list[tuple[tuple[float, ...], float]] = []
    while len(obstacles) < 1200:
        c = (rng.uniform(0, 400), rng.uniform(0, 300))
        r = rng.uniform(1.0, 4.0)
        if clear_of(start, c, r, 4) and clear_of(goal, c, r, 4):
            obstacles.append((c, r))
    header = f"""# 1200 trees in a 400 m x 300 m forest: a dense field for the planner.
version: 1
name: dense-forest
origin: {ORIGIN}
start: {fmt(start)}
goal: {fmt(goal)}
altitude: 15
bounds: {{min: [0, 0], max: [400, 300]}}
vehicle: {{radius: 0.3, firmware: px4}}
safety_margin: 0.5
planner: {{algorithm: optimal, turn_cost: 10}}
mission: {{takeoff_altitude: 10, speed: 4, acceptance_radius: 1, end: rtl}}
"""
    write("dense-forest.yaml", header, obstacles)


def trap() -> None:
    # A concave wall of overlapping circles opening away from the goal, start inside the bowl.
    obstacles = []
    for k in range(19):
        a = math.radians(-90 + k * 10)
        obstacles.append(((100 + 40 * math.cos(a), 100 + 40 * math.sin(a)), 4.5))
    header = f"""# A concave wall (a "bowl") in front of the start, opening away from the goal:
# greedy planners that always head for the goal get stuck inside.
version: 1
name: bowl-trap
origin: {ORIGIN}
start: [110, 100]
goal: [220, 100]
altitude: 20
bounds: {{min: [0, 0], max: [250, 200]}}
vehicle: {{radius: 0.4, firmware: px4}}
safety_margin: 1.0
planner: {{algorithm: optimal, turn_cost: 10}}
mission: {{takeoff_altitude: 20, acceptance_radius: 2, end: rtl}}
"""
    write("bowl-trap.yaml", header, obstacles)


def enclosed() -> None:
    # The goal sits inside a closed ring of overlapping circles: there is no path, and the
    # planner must prove it rather than search forever.
    obstacles = []
    for k in range(24):
        a = 2 * math.pi * k / 24
        obstacles.append(((200 + 30 * math.cos(a), 100 + 30 * math.sin(a)), 5.0))
    rng = random.Random(7)
    for _ in range(20):
        c = (rng.uniform(20, 140), rng.uniform(20, 180))
        if clear_of((10, 100), c, 6, 3):
            obstacles.append((c, rng.uniform(3, 6)))
    header = f"""# The goal is fenced in by a closed ring of obstacles: valid input, but no path
# exists.
version: 1
name: enclosed-goal
origin: {ORIGIN}
start: [10, 100]
goal: [200, 100]
altitude: 20
bounds: {{min: [0, 0], max: [260, 200]}}
vehicle: {{radius: 0.4, firmware: px4}}
safety_margin: 1.0
planner: {{algorithm: optimal, turn_cost: 10}}
mission: {{takeoff_altitude: 20, acceptance_radius: 2, end: rtl}}
"""
    write("enclosed-goal.yaml", header, obstacles)


def spheres() -> None:
    rng = random.Random(3)
    start, goal = (10.0, 10.0, 20.0), (190.0, 150.0, 60.0)
    obstacles: list[tuple[tuple[float, ...], float]] = []
    while len(obstacles) < 150:
        c = (rng.uniform(0, 200), rng.uniform(0, 160), rng.uniform(5, 80))
        r = rng.uniform(3, 9)
        if clear_of(start, c, r, 5) and clear_of(goal, c, r, 5):
            obstacles.append((c, r))
    header = f"""# 150 spheres (balloons, tethered aerostats, no-fly bubbles) in a 3D volume.
version: 1
name: sphere-field
origin: {ORIGIN}
start: {fmt(start)}
goal: {fmt(goal)}
altitude: {{min: 5, max: 90}}
bounds: {{min: [0, 0, 5], max: [200, 160, 90]}}
vehicle: {{radius: 0.5, firmware: px4}}
safety_margin: 1.0
planner: {{algorithm: optimal, turn_cost: 10}}
mission: {{takeoff_altitude: 20, speed: 6, acceptance_radius: 2, end: rtl}}
"""
    write("sphere-field.yaml", header, obstacles)


if __name__ == "__main__":
    dense_field()
    trap()
    enclosed()
    spheres()
