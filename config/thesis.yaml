# The thesis' parameters (appendix D.3 / D.4, §6, §7), in metres, so its results
# can be reproduced: Bresenham traversal, integer hit/miss points without bound,
# the thesis' origin and start-cell rounding, additive global updates.
#   helimap-local-mapper  --config config/thesis.yaml --config-section local_mapper ...
#   helimap-global-mapper --config config/thesis.yaml --config-section global_mapper ...
#   helimap-scanner-driver --config config/thesis.yaml --config-section scanner_driver ...
#   helimap-map-merger    --config config/thesis.yaml --config-section map_merger ...
# 1 ft = 0.3048 m.
local_mapper:
  local_map:
    dims: [30, 30, 3]                          # x_cells, y_cells, z_cells
    cell_size_m: 1.2192                        # 4 ft
    desired_offset_m: [17.6784, 17.6784, 1.8288]  # 58 ft, 58 ft, 6 ft
    max_deviation_m: 1.8288                    # 6 ft
    traversal: bresenham
    update_rule: thesis
    hit_points: 3
    miss_points: -1
    lattice_aligned: false                     # map->x = heli_x - x_offset (appendix C.3)
    thesis_compat: true                        # ROUND((offset - 0.5)/cell) before the move; C.6 clipping
  beam_rotation: thesis                        # Rz(angle) R_sensor R_heli e_x (appendix C.9)
  window_cells: every_cell                     # each cell as its own box, unknown ones too (C.16)
  pose_uncertainty: ignore                     # the nav estimate taken as exact (§3.4)
  update_rate: 4                               # global update every 4 local updates
  conglomerate_tolerance: 0                    # (unused with every_cell: the thesis sent every cell)
  publish_evicted: false                       # the thesis did not hand over leaving cells
  snapshot_changed_only: false                 # the whole window every update (§7.2.1)
global_mapper:
  tree:
    initial_box_lo_m: [-91.44, -91.44, -18.288]  # -300 ft, -300 ft, -60 ft
    initial_box_hi_m: [91.44, 91.44, 1.524]      # 300 ft, 300 ft, 5 ft
    min_cell_size_m: 1.524                       # 5 ft
    merge_tolerance: 3
    add_mode: add                                # occupancy sums (§7.2.2)
    parent_value: mean
    split_policy: longest_axis
    grow: false                                  # the thesis' box is fixed
    cover_test: thesis_x1                        # C.14 as printed: x1 tested three times
    split_children: init_value                   # C.13: a split leaf's children start at init_occupied
    outside: mark_border                         # C.14 case 1: cells outside the box mark its border
  conglomerate_every: 1                          # after every update (§7.3)
  apply_evicted: false
  delta_period_s: 1.0                          # the shared map once per second (§9.1.3)
scanner_driver:
  source: sim
  protocol: ascii                              # the PIC's ASCII lines (§2.5.4)
  calibration: config/laser_calib.yaml
  batch_rate_hz: 20                            # 25 samples per update at 500 Hz (§6.2.1: 20 Hz updates)
  filter:
    max_pending: 25                            # '!' waits for its right neighbour up to one update
map_merger:
  tree:
    initial_box_lo_m: [-91.44, -91.44, -18.288]
    initial_box_hi_m: [91.44, 91.44, 1.524]
    min_cell_size_m: 1.524
    merge_tolerance: 0
  publish_period_s: 1.0
  publish_min_interval_s: 1.0                  # the shared map as the thesis' 1 s clock
