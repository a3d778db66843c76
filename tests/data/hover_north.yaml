# a hover in front of office_a facing away from it (north): the laser never sees
# the building's north face, which is inside the local window (read-back test)
start: [52, -20, -1.0]   # body origin 1 m above the ground when landed
start_yaw_deg: 0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 4}
  - hover: {duration_s: 25}
  - land: {speed_mps: 3}
