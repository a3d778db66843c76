# Position fixes from the shared map (config/missions/gps-dropout.yaml), helicopter 2: waits 45 s on
# the ground, then flies helicopter 1's survey route and loses GPS for 40 s from 55 s into it (flight
# time 100 s): the estimate drifts (a random walk, 0.3 m per root second) and is flagged DEGRADED, while
# the shared map on board already holds what helicopter 1 mapped there.
name: gps-dropout heli2, the survey 45 s later with a 40 s GPS dropout
start: [63, -60, -1.0]   # beside helicopter 1, body origin 1 m above the ground
start_yaw_deg: 90
max_accel_mps2: 2.0
steps:
  - hover: {duration_s: 45}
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
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 150, drift_rate_mps: 0.3, gps_dropouts: [[100, 40]]}
