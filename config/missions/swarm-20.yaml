# Twenty helicopters on short flights around the urban block, on one 2-core
# host: each helicopter's four components (scanner driver with the simulated
# laser, nav source, local mapper, global mapper) in one helimap-container
# process (one DDS participant and executor per vehicle), plus the merger:
# 21 processes. The laser runs at the thesis' 500 Hz; ScanBatches carry 5
# samples (100 Hz), the simulated PIC writes every 5 ms straight into the
# driver's parser (sim.transport: inline: no pty, no thread of its own) and nav
# runs at 100 Hz; the nav source wakes at each pose's stamp and the
# housekeeping clocks ride on those wake-ups, so a vehicle's executor wakes
# about 200 times a second (docs/benchmarks.md, "Twenty helicopters").
# Flights: config/flights/swarm/ (scripts/gen_swarm_flights.py).
name: swarm-20
vehicles: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
dds: config/dds/loopback.xml
out_dir: out-swarm
restart: {max_restarts: 2, backoff_s: 0.5, backoff_max_s: 4.0}
drain_s: 4.0
stop_timeout_s: 20
max_duration_s: 300
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state"]
per_vehicle:
  - name: heli
    exe: helimap-container
    args: ["--components", "global_mapper,local_mapper,nav_source,scanner_driver",
           "--config", "global_mapper=config/global_mapper.yaml", "--set", "global_mapper.state_dir={out}/state",
           "--set", "global_mapper.delta_period_s=0.3",
           "--config", "local_mapper=config/local_mapper.yaml", "--set", "local_mapper.update_rate=4",
           "--config", "nav_source=config/nav_source.yaml", "--set", "nav_source.rate_hz=100",
           "--set", "nav_source.flight_plan=config/flights/swarm/heli{vehicle}.yaml",
           "--set", "nav_source.start_delay_s=3.0",
           "--config", "scanner_driver=config/scanner_driver.yaml",
           "--set", "scanner_driver.sim.flight_plan=config/flights/swarm/heli{vehicle}.yaml",
           "--set", "scanner_driver.sim.start_delay_s=3.0", "--set", "scanner_driver.batch_rate_hz=100",
           "--set", "scanner_driver.sim.write_period_ms=5", "--set", "scanner_driver.sim.transport=inline"]
    ends_mission: true
