# A city block: buildings from a GeoJSON file (one with a courtyard, one lower
# than the flight altitude), the flying area and a crane from a QGroundControl fence, and
# a KML no-fly zone over the hospital's helipad. Fly from one corner of the street grid
# to the opposite one.
version: 1
name: city-block
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [4, 4]
goal: [126, 126]
altitude: 25
vehicle: {radius: 0.5, firmware: px4}
safety_margin: 1.5
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 25, speed: 5, acceptance_radius: 1, end: land}
include: [city-block-buildings.geojson, city-block-fence.plan, city-block-nofly.kml]
obstacles: []
