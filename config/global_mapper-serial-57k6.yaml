# global_mapper options for a 57.6 kbit/s serial radio (the thesis' link, §3.13): 7200 B/s to the site.
# The link budget counts every byte on the wire: the pieces' payload (packed
# leaves), overhead_bytes per piece (headers, the lock round trip) and
# reserved_bytes_per_s for what DDS itself sends (discovery, liveliness; with
# only the global mapper peering with the site, docs/dds.md). Measured on a
# veth pair: tests/integration/test_mission.cpp (two hosts over a radio).
# Missions run with DDS Security (docs/security.md): then DDS itself sends
# ~1.4 kB/s more (encrypted discovery, liveliness, heartbeats and acks, a
# crypto header and tag per submessage), so 3000 are reserved; unsecured,
# 1500 were enough.
tree:
  initial_box_lo_m: [-128.0, -128.0, -32.0]   # 2^k * min cell on every axis: leaves line up with local cells
  initial_box_hi_m: [128.0, 128.0, 32.0]
  min_cell_size_m: 0.5
  merge_tolerance: 1600
  merge_across_sign: false
  add_mode: set
conglomerate_every: 1
save_interval_s: 5.0
delta_period_s: 0.25         # look at the bucket this often
lease_s: 3.0
final_flush_s: 300           # at shutdown, the backlog drains within the budget
compress: true
link:
  budget_bytes_per_s: 7200
  reserved_bytes_per_s: 3000
  burst_s: 2
  region_m: 8.0
  near_vehicle_m: 30.0
  overhead_bytes: 1000
