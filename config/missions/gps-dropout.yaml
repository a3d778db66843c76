# Position fixes from the shared map while GPS is out (docs/position-fix.md; the thesis' footnote 1):
# helicopter 1 surveys the urban block with GPS; helicopter 2 flies the same route 45 s later and
# loses GPS for 40 s (config/flights/gps-dropout-heli2.yaml). Its helimap-position-fix keeps a replica
# of the shared map, freezes it when the nav turns DEGRADED, registers the laser's sweeps against it
# four times a second, and its nav source fuses the fixes into the NavState every process uses.
#   build/bin/helimap-launch config/missions/gps-dropout.yaml [--speed 4]
# The shared map that helicopter 2's drifting poses would have blurred: pose_uncertainty weights
# them down by their sigma, which the fixes keep small.
name: gps-dropout
vehicles: [1, 2]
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
  - name: global_mapper
    exe: helimap-global-mapper
    config: config/global_mapper.yaml
    set: ["state_dir={out}/state"]
  - name: local_mapper
    exe: helimap-local-mapper
    config: config/local_mapper.yaml
  - name: position_fix
    exe: helimap-position-fix
    config: config/position_fix.yaml
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["flight_plan=config/flights/gps-dropout-heli{vehicle}.yaml", "start_delay_s=2.0", "fuse_fixes=true"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    set: ["sim.flight_plan=config/flights/gps-dropout-heli{vehicle}.yaml", "sim.start_delay_s=2.0"]
    ends_mission: true
