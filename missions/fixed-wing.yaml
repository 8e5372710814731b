# The campus demo flown by a small fixed-wing: it cannot turn on a point, so every corner is
# an arc of vehicle.turn_radius (15 m) tangent to both legs. The planner keeps the arcs clear
# of the obstacles, and each corner's waypoint gets an acceptance radius of at least its
# tangent length so that the autopilot starts the turn where the planned arc starts.
version: 1
name: campus-fixed-wing
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0]
goal: [420, 260]
altitude: 40
bounds: {min: [-50, -50], max: [500, 320]}
vehicle: {radius: 0.6, firmware: px4, turn_radius: 15}
safety_margin: 3.0
obstacles:
  - {center: [120, 80], radius: 25, name: water tower}
  - {center: [200, 110], radius: 18, name: oak group north}
  - {center: [190, 160], radius: 22, name: oak group south}
  - {center: [300, 180], radius: 30, name: chapel spire}
  - {center: [260, 90], radius: 15, name: crane}
  - {center: [360, 240], radius: 12, name: antenna mast}
planner: {algorithm: optimal, turn_cost: 10}
mission: {speed: 16, acceptance_radius: 0.5, end: rtl}
