# local_mapper options; every key is documented by: build/bin/helimap-local-mapper --print-config
local_map:
  dims: [80, 80, 12]         # 40 m x 40 m x 6 m around the sensor
  cell_size_m: 0.5
  desired_offset_m: [20.0, 20.0, 3.0]
  max_deviation_m: 1.0
  traversal: exact
  update_rule: clamped
update_rate: 4               # a snapshot every 4 updates (5 Hz at 20 Hz batches)
conglomerate_tolerance: 0
