# Recorded data through the running system: nav_source replays a nav.csv and
# scanner_driver a laser capture, paced on the mission clock (docs/formats.md, docs/protocols.md).
# Make a recording first (or use your own files at these paths):
#   build/bin/helimap-sim-capture --flight config/flights/heli1.yaml \
#       --nav-out out/recording/nav.csv --laser-out out/recording/laser.txt
#   build/bin/helimap-launch config/missions/replay-1.yaml
name: replay-1
vehicles: [1]
dds: config/dds/loopback.xml
out_dir: out
restart: {max_restarts: 2, backoff_s: 0.5, backoff_max_s: 2.0}
drain_s: 3.0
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
  - name: nav_source
    exe: helimap-nav-source
    config: config/nav_source.yaml
    set: ["source=log", "nav_log={out}/recording/nav.csv", "log_t0_s=2.0"]
    ends_mission: true
  - name: scanner_driver
    exe: helimap-scanner-driver
    config: config/scanner_driver.yaml
    set: ["source=capture", "capture_file={out}/recording/laser.txt", "capture_t0_s=2.0", "paced=true"]
    ends_mission: true
