# The goal is fenced in by a closed ring of obstacles: valid input, but no path
# exists.
version: 1
name: enclosed-goal
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [10, 100]
goal: [200, 100]
altitude: 20
bounds: {min: [0, 0], max: [260, 200]}
vehicle: {radius: 0.4, firmware: px4}
safety_margin: 1.0
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 20, acceptance_radius: 2, end: rtl}
obstacles:
  - {center: [230.00, 100.00], radius: 5.00}
  - {center: [228.98, 107.76], radius: 5.00}
  - {center: [225.98, 115.00], radius: 5.00}
  - {center: [221.21, 121.21], radius: 5.00}
  - {center: [215.00, 125.98], radius: 5.00}
  - {center: [207.76, 128.98], radius: 5.00}
  - {center: [200.00, 130.00], radius: 5.00}
  - {center: [192.24, 128.98], radius: 5.00}
  - {center: [185.00, 125.98], radius: 5.00}
  - {center: [178.79, 121.21], radius: 5.00}
  - {center: [174.02, 115.00], radius: 5.00}
  - {center: [171.02, 107.76], radius: 5.00}
  - {center: [170.00, 100.00], radius: 5.00}
  - {center: [171.02, 92.24], radius: 5.00}
  - {center: [174.02, 85.00], radius: 5.00}
  - {center: [178.79, 78.79], radius: 5.00}
  - {center: [185.00, 74.02], radius: 5.00}
  - {center: [192.24, 71.02], radius: 5.00}
  - {center: [200.00, 70.00], radius: 5.00}
  - {center: [207.76, 71.02], radius: 5.00}
  - {center: [215.00, 74.02], radius: 5.00}
  - {center: [221.21, 78.79], radius: 5.00}
  - {center: [225.98, 85.00], radius: 5.00}
  - {center: [228.98, 92.24], radius: 5.00}
  - {center: [58.86, 44.14], radius: 4.95}
  - {center: [28.69, 105.74], radius: 4.10}
  - {center: [26.96, 101.19], radius: 3.11}
  - {center: [72.04, 31.18], radius: 3.27}
  - {center: [70.94, 152.30], radius: 3.37}
  - {center: [46.79, 120.39], radius: 5.84}
  - {center: [89.25, 83.47], radius: 5.93}
  - {center: [25.59, 157.35], radius: 3.87}
  - {center: [37.31, 38.85], radius: 3.93}
  - {center: [117.94, 48.92], radius: 4.74}
  - {center: [96.67, 79.58], radius: 4.64}
  - {center: [27.53, 29.54], radius: 3.62}
  - {center: [101.65, 88.41], radius: 3.94}
  - {center: [90.27, 92.51], radius: 3.90}
  - {center: [115.33, 131.84], radius: 3.73}
  - {center: [88.93, 104.03], radius: 5.63}
  - {center: [107.53, 66.07], radius: 5.94}
  - {center: [34.17, 86.90], radius: 5.27}
  - {center: [38.24, 98.23], radius: 3.12}
  - {center: [100.19, 142.33], radius: 4.72}
