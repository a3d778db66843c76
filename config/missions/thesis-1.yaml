# The thesis' example flight (§8.2.3, Figures 8-5 to 8-11) through the running
# processes in thesis mode: every component takes its section of
# config/thesis.yaml (the thesis' parameters and behaviour: Bresenham, integer
# hit/miss, 30 x 30 x 3 cells of 4 ft, updates of 25 samples at 20 Hz, the
# global map every 4 updates with every cell added, the fixed ±300 ft box of
# 5 ft cells, tolerance 3). One helicopter and the site's merger.
#   build/bin/helimap-launch config/missions/thesis-1.yaml [--speed 10]
# helimap-thesis runs the same flight offline (docs/thesis-reproduction.md).
name: thesis-1
vehicles: [1]
dds: config/dds/loopback.xml
out_dir: out
restart: {max_restarts: 2, backoff_s: 0.5, backoff_max_s: 2.0}
drain_s: 3.0
stop_timeout_s: 15
max_duration_s: 400
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/thesis.yaml
    args: ["--config-section", "map_merger"]
    set: ["state_dir={out}/state"]
per_vehicle:
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/thesis.yaml
    args: ["--config-section", "global_mapper"]
    set: ["state_dir={out}/state"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/thesis.yaml
    args: ["--config-section", "local_mapper"]
    set: ["frames_dir={out}/local_frames/heli{vehicle}", "frame_period_s=3.0"]
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=config/flights/thesis-example.yaml", "start_delay_s=2.0"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/thesis.yaml
    args: ["--config-section", "scanner_driver"]
    set: ["sim.flight_plan=config/flights/thesis-example.yaml", "sim.start_delay_s=2.0"]
    ends_mission: true
