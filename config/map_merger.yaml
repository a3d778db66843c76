# map_merger options; every key is documented by: build/bin/helimap-map-merger --print-config
tree:
  initial_box_lo_m: [-128.0, -128.0, -32.0]
  initial_box_hi_m: [128.0, 128.0, 32.0]
  min_cell_size_m: 0.5
  merge_tolerance: 0
save_interval_s: 5.0
max_lease_s: 10.0
# where vehicles contradict each other the newer confident observation wins: an
# obstacle that left is cleared by any vehicle seeing through its place (sum: the
# plain sum of the vehicles' values; docs/architecture.md)
merge_rule: forget_contradicted
forget_threshold: 810
