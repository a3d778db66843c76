# A scripted change for the moved-obstacle tests: a van parked 10 m north of
# the origin drives off at t = 40 s; a shed stays. NED metres.
name: van drives off
ground: {down: 0.0}
buildings:
  - {name: van, center: [10, 0], size: [4, 2, 2.2], yaw_deg: 0, kind: vehicle, present_s: [0, 40]}
  - {name: shed, center: [16, -12], size: [4, 4, 3], yaw_deg: 0, kind: shed}
