# urban-3 with each helicopter's local and global mapper composed into one
# helimap-container process (one DDS participant and executor, snapshots
# delivered in-process): 10 processes instead of 13, the same maps.
name: urban-3-container
vehicles: [1, 2, 3]
dds: config/dds/loopback.xml
out_dir: out
restart: {max_restarts: 3, backoff_s: 0.5, backoff_max_s: 4.0}
drain_s: 3.0
stop_timeout_s: 15
max_duration_s: 600
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state"]
per_vehicle:
  - name: mappers
    exe: helimap-container
    args: ["--components", "global_mapper,local_mapper",
           "--config", "global_mapper=config/global_mapper.yaml", "--set", "global_mapper.state_dir={out}/state",
           "--config", "local_mapper=config/local_mapper.yaml",
           "--set", "local_mapper.frames_dir={out}/local_frames/heli{vehicle}", "--set", "local_mapper.frame_period_s=3.0"]
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=config/flights/heli{vehicle}.yaml", "start_delay_s=2.0"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    set: ["sim.flight_plan=config/flights/heli{vehicle}.yaml", "sim.start_delay_s=2.0"]
    ends_mission: true
