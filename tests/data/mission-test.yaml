# The integration tests' mission: N vehicles (set by the test), short flights.
name: test-mission
vehicles: [1, 2]
restart: {max_restarts: 3, backoff_s: 0.3, backoff_max_s: 1.0}
drain_s: 2.0
stop_timeout_s: 15
max_duration_s: 240
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state", "save_interval_s=1.0"]
per_vehicle:
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/global_mapper.yaml
    set: ["state_dir={out}/state", "save_interval_s=1.0", "delta_period_s=0.3", "lease_s=1.0"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/local_mapper.yaml
    set: ["frames_dir={out}/local_frames/heli{vehicle}", "frame_period_s=2.0"]
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=tests/data/flight{vehicle}.yaml", "start_delay_s=1.5"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    set: ["sim.flight_plan=tests/data/flight{vehicle}.yaml", "sim.start_delay_s=1.5"]
    ends_mission: true
