# Helicopter 3: low (2.5 m) along the south and west, where the bunkers are.
name: heli3 low sweep
start: [-65, -65, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 0
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 2.5, speed_mps: 1.5}
  - waypoint: {ned: [-60, -5, -2.5], speed_mps: 5}
  - waypoint: {ned: [-18, -8, -2.5], speed_mps: 5}
  - waypoint: {ned: [-12, -52, -2.5], speed_mps: 5}
  - waypoint: {ned: [20, -52, -2.5], speed_mps: 5}
  - land: {speed_mps: 1.0}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 13}
