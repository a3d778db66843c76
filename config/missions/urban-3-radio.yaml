# The urban mission over the thesis' radio: every global mapper under a
# 57.6 kbit/s link budget (config/global_mapper-serial-57k6.yaml), and a long
# drain so the backlog reaches the site after the flights. scripts/bench_radio.sh
# runs it with a watcher on the ground station (docs/benchmarks.md).
#
# Three helicopters over the urban block (thesis §9.1.3: "a test scenario that
# includes three autonomous helicopters"), each with its own scanner driver
# (the simulated laser through a pty), nav source (simulated flight), local
# mapper and global mapper, plus one map merger for the site.
name: urban-3-radio
vehicles: [1, 2, 3]
dds: config/dds/loopback.xml
out_dir: out-radio
restart: {max_restarts: 3, backoff_s: 0.5, backoff_max_s: 4.0}
drain_s: 150.0
stop_timeout_s: 120
max_duration_s: 900
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state"]
  # the live view: http://127.0.0.1:8765/ in a browser, or Foxglove on ws://127.0.0.1:8765/
  - name: ground
    exe: helimap-ground
    set: ["port=0", "url_file={out}/ground.url"]
per_vehicle:
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/global_mapper-serial-57k6.yaml
    set: ["state_dir={out}/state"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/local_mapper.yaml
    set: ["frames_dir={out}/local_frames/heli{vehicle}", "frame_period_s=3.0"]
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
