# The 2-mile survey (scripts/gen_survey_world.py): down the street of
# config/worlds/survey-2mile.yaml at 9 m and 8 m/s, 3.2 km, then land.
name: survey 2 miles
start: [0, 0, -1.0]
start_yaw_deg: 0
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - waypoint: {ned: [3200, 0, -9], speed_mps: 8}
  - land: {speed_mps: 2}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 3200}
