# A small campus around the PX4 SITL default origin: fly from the sports field to the library
# roof (landing there) while keeping clear of the water tower, two tree groups, a crane,
# the chapel spire and an antenna mast.
version: 1
name: campus-demo
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0]
goal: [420, 260]
altitude: 30
bounds: {min: [-50, -50], max: [500, 320]}
vehicle: {radius: 0.4, firmware: px4}
safety_margin: 1.0
obstacles:
  - {center: [120, 80], radius: 25, name: water tower}
  - {center: [200, 110], radius: 18, name: oak group north}
  - {center: [190, 160], radius: 22, name: oak group south}
  - {center: [300, 180], radius: 30, name: chapel spire}
  - {center: [260, 90], radius: 15, name: crane}
  - {center: [360, 240], radius: 12, name: antenna mast}
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 20, speed: 8, acceptance_radius: 2, end: land}
