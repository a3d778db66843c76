# Helicopter 1 watches the van from 10 m for ~25 s, then leaves west and lands
# before the van drives off: its map keeps the van.
name: van heli1
start: [0, 0, -1.0]
start_yaw_deg: 0
max_accel_mps2: 0.5
steps:
  - takeoff: {altitude_m: 0.6, speed_mps: 0.5}   # above the start (1 m up): body 1.6 m, scan plane 1.3 m
  - hover: {duration_s: 24}
  - waypoint: {ned: [0, -30, -1.6], speed_mps: 3}
  - land: {speed_mps: 0.5}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 41}
