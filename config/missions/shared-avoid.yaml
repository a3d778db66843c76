# Helicopters share obstacle data (thesis §9.1.2): helicopter 1 circles
# office_a and maps it; helicopter 2 waits 55 m west of it and then flies to a
# goal on the far side. Its planner (helimap-planner) keeps a replica of the
# live shared map: the direct route crosses office_a, which only helicopter 1
# has seen, so it replans around it before helicopter 2's own laser (20 m)
# could see it, and the simulated flight follows the new route.
name: shared-avoid
vehicles: [1, 2]
dds: config/dds/loopback.xml
out_dir: out-avoid
restart: {max_restarts: 3, backoff_s: 0.5, backoff_max_s: 4.0}
drain_s: 3.0
stop_timeout_s: 15
max_duration_s: 300
site:
  - name: map_merger
    exe: helimap-map-merger
    config: config/map_merger.yaml
    set: ["state_dir={out}/state", "publish_period_s=0.5"]
  - name: planner
    exe: helimap-planner
    args: ["--vehicle-id", "2", "--set", "goal_ned_m=[30, 22, -9]", "--set", "depart_after_s=50",
           "--set", "clearance_m=3", "--set", "speed_mps=4"]
per_vehicle:
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/global_mapper.yaml
    set: ["state_dir={out}/state", "delta_period_s=0.5"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/local_mapper.yaml
    set: ["readback=shared"]
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=config/flights/avoid-heli{vehicle}.yaml", "start_delay_s=2.0", "follow_route=true"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    set: ["sim.flight_plan=config/flights/avoid-heli{vehicle}.yaml", "sim.start_delay_s=2.0", "sim.follow_route=true"]
    ends_mission: true
