# swarm-20 vehicle 1 (scripts/gen_swarm_flights.py): ring start at 0 deg
name: swarm heli1
start: [90.00, 0.00, -1.0]
start_yaw_deg: 180.0
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9.0, speed_mps: 3}
  - waypoint: {ned: [80.00, 0.00, -9.0], speed_mps: 4}
  - orbit: {center: [0, 0], radius_m: 80, speed_mps: 5, turns: 0.1, clockwise: true}
  - land: {speed_mps: 3}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 101}
