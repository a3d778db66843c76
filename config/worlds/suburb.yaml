# A suburban street, a different kind of world from the urban block: thin
# street-light poles, a power line strung between two masts, trees (a trunk
# under a canopy), houses with stepped (sloped) roofs, and a carport roof on
# posts (an overhang with free space under it). NED metres; `base_m` lifts a
# box off the ground (its underside, metres above the ground).
name: suburb
seed: 12
area: {north: [-45, 45], east: [-45, 45]}
ground: {down: 0.0}
buildings:
  # houses: walls 3 m, a roof stepped in three tiers along its ridge
  - {name: house_1, center: [20, -20], size: [10, 8, 3], yaw_deg: 0, kind: house}
  - {name: house_1_roof_1, center: [20, -20], size: [10, 6, 0.8], base_m: 3.0, yaw_deg: 0, kind: roof}
  - {name: house_1_roof_2, center: [20, -20], size: [10, 4, 0.8], base_m: 3.8, yaw_deg: 0, kind: roof}
  - {name: house_1_roof_3, center: [20, -20], size: [10, 2, 0.7], base_m: 4.6, yaw_deg: 0, kind: roof}
  - {name: house_2, center: [20, 18], size: [12, 9, 3.5], yaw_deg: 25, kind: house}
  - {name: house_2_roof_1, center: [20, 18], size: [12, 7, 0.8], base_m: 3.5, yaw_deg: 25, kind: roof}
  - {name: house_2_roof_2, center: [20, 18], size: [12, 4.5, 0.8], base_m: 4.3, yaw_deg: 25, kind: roof}
  - {name: house_2_roof_3, center: [20, 18], size: [12, 2, 0.8], base_m: 5.1, yaw_deg: 25, kind: roof}
  - {name: house_3, center: [-22, -15], size: [9, 9, 6], yaw_deg: -10, kind: house}
  - {name: house_3_roof_1, center: [-22, -15], size: [9, 6.5, 0.7], base_m: 6.0, yaw_deg: -10, kind: roof}
  - {name: house_3_roof_2, center: [-22, -15], size: [9, 3.5, 0.7], base_m: 6.7, yaw_deg: -10, kind: roof}
  # a carport: a roof slab on four posts, open underneath
  - {name: carport_roof, center: [-20, 12], size: [6, 5, 0.3], base_m: 2.6, yaw_deg: 0, kind: overhang}
  - {name: carport_post_1, center: [-22.8, 9.7], size: [0.3, 0.3, 2.6], yaw_deg: 0, kind: pole}
  - {name: carport_post_2, center: [-17.2, 9.7], size: [0.3, 0.3, 2.6], yaw_deg: 0, kind: pole}
  - {name: carport_post_3, center: [-22.8, 14.3], size: [0.3, 0.3, 2.6], yaw_deg: 0, kind: pole}
  - {name: carport_post_4, center: [-17.2, 14.3], size: [0.3, 0.3, 2.6], yaw_deg: 0, kind: pole}
  # a balcony overhang on house_3's south side
  - {name: balcony, center: [-27.6, -15.8], size: [2.4, 6, 0.3], base_m: 3.2, yaw_deg: -10, kind: overhang}
  # street lights along the street (east-west at north 0)
  - {name: light_1, center: [3, -30], size: [0.25, 0.25, 7], yaw_deg: 0, kind: pole}
  - {name: light_2, center: [3, -10], size: [0.25, 0.25, 7], yaw_deg: 0, kind: pole}
  - {name: light_3, center: [3, 10], size: [0.25, 0.25, 7], yaw_deg: 0, kind: pole}
  - {name: light_4, center: [3, 30], size: [0.25, 0.25, 7], yaw_deg: 0, kind: pole}
  # a power line: two masts and the wire between them, 6 m up
  - {name: mast_west, center: [-5, -32], size: [0.35, 0.35, 8], yaw_deg: 0, kind: pole}
  - {name: mast_east, center: [-5, 32], size: [0.35, 0.35, 8], yaw_deg: 0, kind: pole}
  - {name: wire, center: [-5, 0], size: [64, 0.12, 0.12], base_m: 6.3, yaw_deg: 90, kind: wire}
  # trees: a trunk under a canopy
  - {name: tree_1_trunk, center: [35, 0], size: [0.4, 0.4, 3], yaw_deg: 0, kind: trunk}
  - {name: tree_1_canopy, center: [35, 0], size: [4, 4, 4], base_m: 3, yaw_deg: 45, kind: canopy}
  - {name: tree_2_trunk, center: [-35, 30], size: [0.5, 0.5, 2.5], yaw_deg: 0, kind: trunk}
  - {name: tree_2_canopy, center: [-35, 30], size: [5, 5, 5], base_m: 2.5, yaw_deg: 20, kind: canopy}
  - {name: tree_3_trunk, center: [8, 38], size: [0.35, 0.35, 3], yaw_deg: 0, kind: trunk}
  - {name: tree_3_canopy, center: [8, 38], size: [3, 3, 3], base_m: 3, yaw_deg: 0, kind: canopy}
