# global_mapper options; every key is documented by: build/bin/helimap-global-mapper --print-config
tree:
  initial_box_lo_m: [-128.0, -128.0, -32.0]   # 2^k * min cell on every axis: leaves line up with local cells
  initial_box_hi_m: [128.0, 128.0, 32.0]
  min_cell_size_m: 0.5
  merge_tolerance: 1600      # free siblings merge (any two free values, -405..-1992) ...
  merge_across_sign: false   # ... but never an occupied with a free one (docs/benchmarks.md)
  add_mode: set
conglomerate_every: 4       # snapshots arrive at 20 Hz: the tree is conglomerated at 5 Hz
save_interval_s: 5.0
delta_period_s: 0.1          # changes go to the merger as soon as a snapshot brings some, at most 10 per s
lease_s: 3.0
