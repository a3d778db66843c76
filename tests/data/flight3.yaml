# short test flight: low along the south side
start: [-60, -5, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 90
steps:
  - takeoff: {altitude_m: 2.5, speed_mps: 2}
  - waypoint: {ned: [-18, -8, -2.5], speed_mps: 6}
  - waypoint: {ned: [-12, -45, -2.5], speed_mps: 6}
  - land: {speed_mps: 2}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 23}
