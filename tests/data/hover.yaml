# a long hover in front of office_a, for the nav-stall test
start: [52, -20, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 180
steps:
  - takeoff: {altitude_m: 9, speed_mps: 4}
  - hover: {duration_s: 40}
  - land: {speed_mps: 3}
