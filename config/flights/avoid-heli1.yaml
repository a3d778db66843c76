# Helicopter 1 of the shared-avoid mission: circles office_a at 9 m, 20 m from its
# centre (every wall within its laser's reach), and lands.
name: avoid heli1
start: [60, -60, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 90
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - hover: {duration_s: 2}
  - waypoint: {ned: [50, -20, -9], speed_mps: 5}
  - orbit: {center: [30, -20], radius_m: 20, speed_mps: 5, turns: 1, clockwise: true}
  - waypoint: {ned: [60, -60, -9], speed_mps: 5}
  - land: {speed_mps: 1.5}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 11}
