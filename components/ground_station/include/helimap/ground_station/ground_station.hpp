// ground_station (helimap-ground, one per site): what the operators watch while
// the mission flies. It keeps a replica of the shared map (live::ReplicaClient:
// a snapshot, then the SharedMapDelta stream), the vehicles' poses, trails,
// routes and local windows, the change events, the lock holder and every
// component's diagnostics, and serves them over HTTP + WebSocket in the
// Foxglove WebSocket protocol (web::FoxgloveServer): Foxglove connects to it
// directly, and helimap's own page (web/, three.js) is one more client of the
// same channels. Bound to 127.0.0.1 unless `bind` says otherwise.
// Channels and messages: docs/ground-station.md.
#pragma once

#include "helimap/live/live.hpp"
#include "helimap/runtime/component.hpp"

#include <memory>
#include <string>

namespace helimap::ground_station {

struct Options {
  std::string bind = "127.0.0.1";                         // the address served on (0.0.0.0: every interface)
  int port = 8765;                                        // Foxglove's default; 0: any free port
  std::string web_root;                                   // the page (empty: the one built or installed with helimap)
  std::string three_dir = "/usr/share/javascript/three";  // Debian's libjs-three
  std::string url_file;           // write the URL here once serving (for scripts); empty: no file
  double publish_period_s = 0.2;  // map updates, vehicles and status this often
  double tile_m = 16;             // the map's scene tiles (north x east)
  double ground_down_m = 0;       // colour scale: height 0 at this NED down
  double colour_span_m = 30;      // colour scale: height at its top
  double free_cell_m = 4;         // free space, coarse, on /helimap/free (0: not sent)
  double trail_spacing_m = 1.0;   // a trail point every this far
  int trail_points = 3000;        // per vehicle, the newest kept
  int recent_changes = 200;       // change events a new client is sent
  double snapshot_timeout_s = 5.0;
};

void describe(config::Schema& s, Options& o);

class GroundStation : public runtime::Component {
 public:
  GroundStation(runtime::Context ctx, Options o);
  ~GroundStation() override;
  void configure(dds::Executor& exec) override;
  void deactivate() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

runtime::ComponentSpec spec();

}  // namespace helimap::ground_station
