# Helicopter 2: into the courtyard between the wings, hovers, then east and
# south past office_b and warehouse_2. A GPS dropout on the way (thesis §3.4).
name: heli2 courtyard
start: [60, 8, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 180
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - waypoint: {ned: [22, 8, -9], speed_mps: 5}
  - waypoint: {ned: [2, 8, -9], speed_mps: 2}
  - hover: {duration_s: 4}
  - waypoint: {ned: [22, 8, -9], speed_mps: 2}
  - waypoint: {ned: [15, 56, -9], speed_mps: 5}
  - waypoint: {ned: [-30, 56, -9], speed_mps: 5}
  - waypoint: {ned: [-30, 5, -9], speed_mps: 5}
  - land: {speed_mps: 1.5}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 12, gps_dropouts: [[40, 6]]}
