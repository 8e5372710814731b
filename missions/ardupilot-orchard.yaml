# An orchard survey leg near ArduPilot's SITL home (CMAC, Canberra): southern latitudes and
# ArduPilot's home-at-seq-0 rule. Lands at the goal.
version: 1
name: orchard-ardupilot
origin: {lat: -35.363261, lon: 149.165230, alt: 584.0}
start: [-10, -10]
goal: [250, 140]
altitude: 25
bounds: {min: [-40, -40], max: [300, 200]}
vehicle: {radius: 0.6, firmware: ardupilot}
safety_margin: 1.5
obstacles:
  - {center: [40, 20], radius: 8, name: gum tree}
  - {center: [80, 50], radius: 14, name: shed}
  - {center: [120, 60], radius: 10, name: windmill}
  - {center: [150, 110], radius: 16, name: water tank}
  - {center: [200, 90], radius: 12, name: silo}
  - {center: [60, 100], radius: 9, name: power pole}
  - {center: [220, 150], radius: 6, name: scarecrow}
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 15, speed: 5, acceptance_radius: 1.5, end: land}
