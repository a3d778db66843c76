# The example flight of the thesis' §8.2.3 (Figures 8-5 to 8-11) on helimap's
# urban block, at the thesis' constant height of 30 ft (9.144 m) with the
# horizontal scanner: take off in front of the first building (office_a) and
# hover there, move around to its east, fly between it and the courtyard
# building, into the courtyard (over bunker_2), out again, finish circling the
# first building and land in a clearing north-east of it. About 2 minutes, as the thesis'
# "quick 2-3 minute missions". Used by helimap-thesis (docs/thesis-reproduction.md).
name: thesis example flight
start: [2, -25, -1.0]    # body origin 1 m above the ground when landed; office_a ~12 m ahead
start_yaw_deg: 0         # facing north, at the building
max_accel_mps2: 1.5
steps:
  - takeoff: {altitude_m: 9.144, speed_mps: 1.5}
  - hover: {duration_s: 8}                               # Figure 8-6: hovering at 30 ft in front of it
  - waypoint: {ned: [8, -6, -9.144], speed_mps: 2.5}
  - waypoint: {ned: [30, -3, -9.144], speed_mps: 2.5}    # Figure 8-7: east of the first building
  - waypoint: {ned: [22, 8, -9.144], speed_mps: 2.5}     # Figure 8-8: between the two buildings
  - waypoint: {ned: [4, 8, -9.144], speed_mps: 2}        # Figure 8-9: in the courtyard, over bunker_2
  - hover: {duration_s: 4}
  - waypoint: {ned: [22, 8, -9.144], speed_mps: 2.5}
  - waypoint: {ned: [30, 6, -9.144], speed_mps: 2.5}
  - orbit: {center: [30, -20], radius_m: 26, speed_mps: 3, turns: 1, clockwise: false}  # Figure 8-10
  - waypoint: {ned: [58, 10, -9.144], speed_mps: 2.5}   # to a clearing: nothing within the laser's 19.8 m
  - land: {speed_mps: 1.5}                               # Figure 8-11: on the ground
nav_noise: {position_sigma_m: 0.0, attitude_sigma_rad: 0.0, seed: 1}
