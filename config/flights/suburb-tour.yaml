# A tour of the suburb (config/worlds/suburb.yaml) at three heights, so the
# horizontal scanner's plane cuts posts and trunks (2.3 m), roofs, canopies
# and the carport's roof (4.3 m), the power line and the tallest roof (6.65 m;
# the scanner hangs 0.3 m below the body origin). Used by the accuracy test.
name: suburb tour
start: [0, -42, -1.0]
start_yaw_deg: 90
max_accel_mps2: 0.5   # gentle: at 2.3 m a steeper pitch would put the scan plane on the ground
steps:
  - takeoff: {altitude_m: 2.3, speed_mps: 1.5}
  - waypoint: {ned: [0, 0, -2.3], speed_mps: 3}
  - waypoint: {ned: [0, 40, -2.3], speed_mps: 3}
  - waypoint: {ned: [-12, 40, -2.3], speed_mps: 3}
  - waypoint: {ned: [-12, -40, -2.3], speed_mps: 3}
  - waypoint: {ned: [-12, -40, -4.3], speed_mps: 1}
  - waypoint: {ned: [10, -40, -4.3], speed_mps: 3}
  - waypoint: {ned: [10, 40, -4.3], speed_mps: 3}
  - waypoint: {ned: [-5, 40, -6.65], speed_mps: 2}
  - waypoint: {ned: [-2, -38, -6.65], speed_mps: 3}
  - hover: {duration_s: 2}
  - land: {speed_mps: 1.5}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 31}
