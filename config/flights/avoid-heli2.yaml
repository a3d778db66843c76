# Helicopter 2 of the shared-avoid mission: takes off 55 m west of office_a and
# waits (hovering) for its planner's route to a goal on the far side; the route
# replaces the rest of this plan (nav_source and scanner_driver follow_route).
name: avoid heli2
start: [30, -75, -1.0]
start_yaw_deg: 90
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - hover: {duration_s: 150}
  - land: {speed_mps: 1.5}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 12}
