# swarm-20 vehicle 18 (scripts/gen_swarm_flights.py): ring start at 306 deg
name: swarm heli18
start: [52.90, -72.81, -1.0]
start_yaw_deg: 126.0
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 10.5, speed_mps: 3}
  - waypoint: {ned: [47.02, -64.72, -10.5], speed_mps: 4}
  - orbit: {center: [0, 0], radius_m: 80, speed_mps: 5, turns: 0.1, clockwise: true}
  - land: {speed_mps: 3}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 118}
