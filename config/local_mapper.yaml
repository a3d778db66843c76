# local_mapper options; every key is documented by: build/bin/helimap-local-mapper --print-config
local_map:
  dims: [80, 80, 12]         # 40 m x 40 m x 6 m around the sensor
  cell_size_m: 0.5
  desired_offset_m: [20.0, 20.0, 3.0]
  max_deviation_m: 1.0
  traversal: exact
  update_rule: clamped
update_rate: 12              # a snapshot of the changed cells every 12 batches (~21 Hz at 250 Hz batches; the thesis: 4 at 20 Hz)
conglomerate_tolerance: 0
