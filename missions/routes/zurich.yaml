# Obstacles around PX4 SITL's home (Zurich), for the example mission zurich-inspection.plan
# (QGroundControl, AMSL altitudes).
version: 1
name: zurich-obstacles
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, -30]
goal: [10, -30]
altitude: 35
vehicle: {radius: 0.4, firmware: px4}
safety_margin: 1.0
obstacles:
  - {center: [120, 12], radius: 10, name: oak}
  - {center: [200, 30], radius: 8, name: lime tree}
  - {center: [240, 235], radius: 12, height: 60, name: crane}
  - {center: [60, 140], radius: 6, name: antenna}
  - {center: [300, 300], radius: 15, name: chapel}
