# Position fixes from the shared map (config/missions/gps-dropout.yaml), helicopter 1: the 150 s
# survey of the urban block with GPS throughout; its map is on board helicopter 2 through the merger.
name: gps-dropout heli1, the survey with GPS
start: [60, -60, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 90
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - waypoint: {ned: [56, -20, -9], speed_mps: 4}
  - orbit: {center: [30, -20], radius_m: 26, speed_mps: 4, turns: 1, clockwise: true}
  - waypoint: {ned: [22, 8, -9], speed_mps: 4}
  - waypoint: {ned: [15, 56, -9], speed_mps: 4}
  - waypoint: {ned: [-30, 56, -9], speed_mps: 4}
  - waypoint: {ned: [-30, 5, -9], speed_mps: 4}
  - waypoint: {ned: [-60, -5, -9], speed_mps: 4}
  - hover: {duration_s: 3}
  - land: {speed_mps: 1.5}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 151}
