# The thesis' urban block (Figure 8-4): office buildings at odd angles,
# warehouses, bunkers, and a courtyard between wings. NED metres; a building
# stands on the ground; `size` is [length along yaw, width, height].
name: urban block
seed: 84
area: {north: [-70, 70], east: [-70, 70]}
ground: {down: 0.0}
buildings:
  - {name: office_a, center: [30, -20], size: [30, 14, 22], yaw_deg: 17, kind: office}
  - {name: office_b, center: [-5, 35], size: [26, 12, 18], yaw_deg: -28, kind: office}
  - {name: office_c, center: [-35, -30], size: [18, 18, 25], yaw_deg: 40, kind: office}
  - {name: warehouse_1, center: [45, 40], size: [24, 16, 10], yaw_deg: 0, kind: warehouse}
  - {name: warehouse_2, center: [-50, 25], size: [20, 12, 10], yaw_deg: 90, kind: warehouse}
  - {name: bunker_1, center: [5, -45], size: [6, 6, 3], yaw_deg: 0, kind: bunker}
  - {name: bunker_2, center: [2, 8], size: [4, 4, 3], yaw_deg: 10, kind: bunker, courtyard: true}
  - {name: court_west, center: [0, -2], size: [24, 5, 12], yaw_deg: 0, kind: office, courtyard: true}
  - {name: court_east, center: [0, 18], size: [24, 5, 12], yaw_deg: 0, kind: office, courtyard: true}
  - {name: court_south, center: [-10, 8], size: [5, 15, 12], yaw_deg: 0, kind: office, courtyard: true}
