# Three helicopters over the urban block (thesis §9.1.3: "a test scenario that
# includes three autonomous helicopters"), each with its own scanner driver
# (the simulated laser through a pty), nav source (simulated flight), local
# mapper and global mapper, plus one map merger for the site.
name: urban-3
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
    # a copy of the shared map every 6 s for the report's animation (out/shared_growth.gif)
    set: ["state_dir={out}/state", "history_period_s=6"]
  # the live view: http://127.0.0.1:8765/ in a browser, or Foxglove on ws://127.0.0.1:8765/
  - name: ground
    exe: helimap-ground
    set: ["port=8765", "url_file={out}/ground.url"]
per_vehicle:
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/global_mapper.yaml
    set: ["state_dir={out}/state"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/local_mapper.yaml
    # one sample per ScanBatch (below): a snapshot every 24 batches (~21 Hz)
    set: ["frames_dir={out}/local_frames/heli{vehicle}", "frame_period_s=3.0", "update_rate=24"]
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=config/flights/heli{vehicle}.yaml", "start_delay_s=2.0"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    # the low-latency profile: every sample is its own ScanBatch (stamp -> local map p99 <= 5 ms;
    # config/scanner_driver.yaml's 2 per batch costs half the messages, p99 ~6 ms)
    set: ["sim.flight_plan=config/flights/heli{vehicle}.yaml", "sim.start_delay_s=2.0", "batch_rate_hz=500"]
    ends_mission: true
