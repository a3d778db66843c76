# short test flight: north of the courtyard, east towards office_b, land
start: [40, 8, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 180
steps:
  - takeoff: {altitude_m: 9, speed_mps: 3}
  - waypoint: {ned: [22, 8, -9], speed_mps: 6}
  - waypoint: {ned: [15, 40, -9], speed_mps: 6}
  - land: {speed_mps: 3}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 22}
