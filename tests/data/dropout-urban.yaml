# The 150 s survey (config/flights/survey-150.yaml) with a 40 s GPS dropout from t = 55 s, for the
# position-fix test: the nav estimate drifts (a random walk, 0.3 m per root second), DEGRADED.
name: survey 150 s, 40 s GPS dropout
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
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 150, drift_rate_mps: 0.3, gps_dropouts: [[55, 40]]}
