# Helicopter 2 waits on the ground 30 m east, out of the laser's reach, takes
# off after the van has gone, and looks through its place from 4 m east of it.
name: van heli2
start: [10, 32, -1.0]
start_yaw_deg: -90
max_accel_mps2: 0.5
steps:
  - hover: {duration_s: 45}
  - takeoff: {altitude_m: 0.6, speed_mps: 0.5}   # above the start (1 m up): body 1.6 m, scan plane 1.3 m
  - waypoint: {ned: [10, 6, -1.6], speed_mps: 3}
  - hover: {duration_s: 15}
  - land: {speed_mps: 0.5}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 42}
