# Helicopter 1 watches the van from 10 m; after it has driven off (t = 40 s)
# it sinks (scan plane 0.75 m, where it saw the van while taking off) and
# climbs (scan plane 2.3 m) slowly, so the plane crosses every height where
# it saw the van, and lands.
name: van heli1 stays
start: [0, 0, -1.0]
start_yaw_deg: 0
max_accel_mps2: 0.5
steps:
  - takeoff: {altitude_m: 0.6, speed_mps: 0.5}   # above the start (1 m up): body 1.6 m, scan plane 1.3 m
  - hover: {duration_s: 42}
  - waypoint: {ned: [0, 0, -1.05], speed_mps: 0.1}
  - hover: {duration_s: 5}
  - waypoint: {ned: [0, 0, -2.6], speed_mps: 0.1}
  - hover: {duration_s: 3}
  - land: {speed_mps: 0.5}
nav_noise: {position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: 43}
