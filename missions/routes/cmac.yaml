# Obstacles around ArduPilot SITL's home (CMAC), for the example missions cmac-survey.plan
# (QGroundControl) and cmac-mavproxy.waypoints (MAVProxy). Heights are metres above the
# origin: the shed (12 m) is lower than the legs that pass over it.
version: 1
name: cmac-obstacles
origin: {lat: -35.363261, lon: 149.165230, alt: 584.0}
start: [0, -30]
goal: [10, -30]
altitude: 30
vehicle: {radius: 0.5, firmware: ardupilot}
safety_margin: 1.0
obstacles:
  - {center: [160, 110], radius: 15, name: tower}
  - {center: [80, 220], radius: 12, height: 12, name: shed}
  - {center: [-60, 170], radius: 10, height: 60, name: silo}
  - {center: [-60, 60], radius: 6, height: 45, name: mast}
  - {center: [-100, 10], radius: 12, name: pond trees}
  - {center: [-195, -90], radius: 14, height: 40, name: hangar}
  - {center: [-120, -190], radius: 8, name: windsock pole}
  - {center: [90, -140], radius: 20, name: water tank}
