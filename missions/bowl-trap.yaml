# A concave wall (a "bowl") in front of the start, opening away from the goal:
# greedy planners that always head for the goal get stuck inside.
version: 1
name: bowl-trap
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [110, 100]
goal: [220, 100]
altitude: 20
bounds: {min: [0, 0], max: [250, 200]}
vehicle: {radius: 0.4, firmware: px4}
safety_margin: 1.0
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 20, acceptance_radius: 2, end: rtl}
obstacles:
  - {center: [100.00, 60.00], radius: 4.50}
  - {center: [106.95, 60.61], radius: 4.50}
  - {center: [113.68, 62.41], radius: 4.50}
  - {center: [120.00, 65.36], radius: 4.50}
  - {center: [125.71, 69.36], radius: 4.50}
  - {center: [130.64, 74.29], radius: 4.50}
  - {center: [134.64, 80.00], radius: 4.50}
  - {center: [137.59, 86.32], radius: 4.50}
  - {center: [139.39, 93.05], radius: 4.50}
  - {center: [140.00, 100.00], radius: 4.50}
  - {center: [139.39, 106.95], radius: 4.50}
  - {center: [137.59, 113.68], radius: 4.50}
  - {center: [134.64, 120.00], radius: 4.50}
  - {center: [130.64, 125.71], radius: 4.50}
  - {center: [125.71, 130.64], radius: 4.50}
  - {center: [120.00, 134.64], radius: 4.50}
  - {center: [113.68, 137.59], radius: 4.50}
  - {center: [106.95, 139.39], radius: 4.50}
  - {center: [100.00, 140.00], radius: 4.50}
