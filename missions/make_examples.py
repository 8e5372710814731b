"""Regenerate the generated example maps (dense field, trap, enclosed goal, sphere field,
and the city block with its GeoJSON buildings, QGroundControl fence and KML no-fly zone).

Deterministic: ``python missions/make_examples.py`` rewrites the same files byte for byte.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import pymap3d

HERE = Path(__file__).parent
ORIGIN = "{lat: 47.397742, lon: 8.545594, alt: 488.0}"
LAT0, LON0, ALT0 = 47.397742, 8.545594, 488.0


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


def geo(x: float, y: float) -> tuple[float, float]:
    """Local metres -> (lat, lon) around the examples' origin, rounded to ~1 mm."""
    lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, LAT0, LON0, ALT0)
    return round(float(lat), 8), round(float(lon), 8)


def qt_json(value: object, indent: int = 0) -> str:
    """JSON as QGroundControl writes it (Qt's QJsonDocument::Indented): keys sorted, four
    spaces, integral numbers without a fraction, empty arrays and objects on two lines."""
    pad, inner = "    " * indent, "    " * (indent + 1)
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(k)}: {qt_json(value[k], indent + 1)}" for k in sorted(value)]
        return "{\n" + ",\n".join(items) + ("\n" if items else "") + pad + "}"
    if isinstance(value, list):
        items = [inner + qt_json(v, indent + 1) for v in value]
        return "[\n" + ",\n".join(items) + ("\n" if items else "") + pad + "]"
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return json.dumps(value)


def city_block() -> None:
    """Nine 30 m blocks and 10 m streets; buildings in GeoJSON (one with a courtyard, one
    lower than the flight altitude), a QGroundControl fence (the workspace and a crane) and a
    KML no-fly zone over the hospital's helipad block."""
    rng = random.Random(17)
    features = []
    k = 0
    for bx in range(3):
        for by in range(3):
            if (bx, by) == (1, 1):
                continue  # the hospital block: the KML no-fly zone covers it
            x0, y0 = 10 + 40 * bx, 10 + 40 * by
            if (bx, by) == (2, 2):  # a terrace: three houses wall to wall
                for part in range(3):
                    px, depth = x0 + 3 + 8 * part, rng.uniform(9, 12)
                    ring = [
                        (px, y0 + 4),
                        (px + 8, y0 + 4),
                        (px + 8, y0 + 4 + depth),
                        (px, y0 + 4 + depth),
                    ]
                    coords = [[geo(x, y)[1], geo(x, y)[0]] for x, y in [*ring, ring[0]]]
                    features.append(
                        {
                            "type": "Feature",
                            "properties": {"name": f"terrace {part}", "height": 30.0},
                            "geometry": {"type": "Polygon", "coordinates": [coords]},
                        }
                    )
                continue
            for part in range(1 if (bx, by) == (0, 0) else 2):
                w = rng.uniform(8, 12)
                h = rng.uniform(18, 26)
                px = x0 + rng.uniform(1, 3) + part * 15
                py = y0 + rng.uniform(1, 3)
                ring = [(px, py), (px + w, py), (px + w, py + h), (px, py + h)]
                if (bx, by, part) == (2, 0, 0):  # an L-shaped hall
                    ring = [
                        (px, py),
                        (px + w, py),
                        (px + w, py + 8),
                        (px + 4, py + 8),
                        (px + 4, py + h),
                        (px, py + h),
                    ]
                height = round(rng.uniform(26, 45), 1)
                if (bx, by, part) == (0, 2, 1):
                    height = 8.0  # a garage: lower than the 25 m flight altitude
                coords = [[geo(x, y)[1], geo(x, y)[0]] for x, y in [*ring, ring[0]]]
                rings = [coords]
                if (bx, by, part) == (0, 1, 0):  # a courtyard (a hole: flown around anyway)
                    cx, cy = px + w / 2, py + h / 2
                    hole = [(cx - 2, cy - 3), (cx - 2, cy + 3), (cx + 2, cy + 3), (cx + 2, cy - 3)]
                    rings.append([[geo(x, y)[1], geo(x, y)[0]] for x, y in [*hole, hole[0]]])
                features.append(
                    {
                        "type": "Feature",
                        "properties": {"name": f"building {k}", "height": height},
                        "geometry": {"type": "Polygon", "coordinates": rings},
                    }
                )
                k += 1
    doc = {"type": "FeatureCollection", "features": features}
    (HERE / "city-block-buildings.geojson").write_text(json.dumps(doc, indent=1) + "\n")

    # The fence the operator drew in QGroundControl 4 (saved as QGC saves a plan): the
    # inclusion polygon is the flying area, the exclusion circle a tower crane.
    area = [(-15, -15), (140, -15), (140, 60), (130, 140), (-15, 140)]
    plan = {
        "fileType": "Plan",
        "geoFence": {
            "circles": [
                {
                    "circle": {"center": list(geo(45, 85)), "radius": 2.5},
                    "inclusion": False,
                    "version": 1,
                }
            ],
            "polygons": [
                {"inclusion": True, "polygon": [list(geo(x, y)) for x, y in area], "version": 1}
            ],
            "version": 2,
        },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": 12,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": [],
            "plannedHomePosition": [LAT0, LON0, ALT0],
            "vehicleType": 2,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    (HERE / "city-block-fence.plan").write_text(qt_json(plan) + "\n")

    helipad = [(48, 48), (72, 48), (72, 72), (48, 72)]
    coords = " ".join(f"{geo(x, y)[1]},{geo(x, y)[0]},0" for x, y in [*helipad, helipad[0]])
    kml = f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2">
  <Document>
    <name>city-block no-fly zones</name>
    <Folder>
      <name>hospital</name>
      <Placemark>
        <name>helipad approach</name>
        <Polygon>
          <outerBoundaryIs>
            <LinearRing>
              <coordinates>{coords}</coordinates>
            </LinearRing>
          </outerBoundaryIs>
        </Polygon>
      </Placemark>
    </Folder>
  </Document>
</kml>
"""
    (HERE / "city-block-nofly.kml").write_text(kml)
    header = f"""# A city block: buildings from a GeoJSON file (one with a courtyard, one lower
# than the flight altitude), the flying area and a crane from a QGroundControl fence, and
# a KML no-fly zone over the hospital's helipad. Fly from one corner of the street grid
# to the opposite one.
version: 1
name: city-block
origin: {ORIGIN}
start: [4, 4]
goal: [126, 126]
altitude: 25
vehicle: {{radius: 0.5, firmware: px4}}
safety_margin: 1.5
planner: {{algorithm: optimal, turn_cost: 10}}
mission: {{takeoff_altitude: 25, speed: 5, acceptance_radius: 1, end: land}}
include: [city-block-buildings.geojson, city-block-fence.plan, city-block-nofly.kml]
obstacles: []
"""
    (HERE / "city-block.yaml").write_text(header)


if __name__ == "__main__":
    city_block()
    dense_field()
    trap()
    enclosed()
    spheres()
