# short test flight: east of office_a, a quarter orbit, land
start: [60, -60, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 90
steps:
  - takeoff: {altitude_m: 9, speed_mps: 3}
  - waypoint: {ned: [56, -20, -9], speed_mps: 6}
  - orbit: {center: [30, -20], radius_m: 26, speed_mps: 6, turns: 0.25, clockwise: true}
  - land: {speed_mps: 3}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 21}
