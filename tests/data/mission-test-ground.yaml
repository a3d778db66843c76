# The ground station's test mission (tests/web/ground_test.sh): two short
# flights (office_a, the courtyard), the merger and helimap-ground on any free
# port (its URL written to {out}/ground.url). A long drain keeps the site up
# after the flights end, while the test's clients compare what they hold.
name: test-mission-ground
vehicles: [1, 2]
restart: {max_restarts: 3, backoff_s: 0.3, backoff_max_s: 1.0}
drain_s: 90
stop_timeout_s: 15
max_duration_s: 300
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state", "save_interval_s=1.0"]
  - name: ground
    exe: helimap-ground
    set: ["port=0", "url_file={out}/ground.url"]
per_vehicle:
  - name: mappers
    exe: helimap-container
    args: ["--components", "global_mapper,local_mapper",
           "--config", "global_mapper=config/global_mapper.yaml",
           "--set", "global_mapper.state_dir={out}/state", "--set", "global_mapper.save_interval_s=1.0",
           "--set", "global_mapper.delta_period_s=0.3", "--set", "global_mapper.lease_s=1.0",
           "--config", "local_mapper=config/local_mapper.yaml"]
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
