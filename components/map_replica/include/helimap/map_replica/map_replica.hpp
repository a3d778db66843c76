// map_replica: an exact replica of the shared map, kept live from one snapshot
// plus the SharedMapDelta stream (live::ReplicaClient, core::MapReplica),
// resynchronising by itself after a gap. Optionally serves queries on it
// (a map server beside the merger) and saves it (to compare, or to fly with).
#pragma once

#include "helimap/live/live.hpp"
#include "helimap/runtime/component.hpp"

namespace helimap::map_replica {

struct Options {
  uint32_t map_id = 0;            // the map replicated (0: the shared map)
  std::string save_file;          // empty: never saved; else saved at shutdown and every save_interval_s
  double save_interval_s = 0;     // 0: only at shutdown
  bool serve_queries = false;     // answer queries on the replica
  double query_cpu_share = 0.25;  // of a core, per peer (live::QueryBudget; 0: no limit)
  uint32_t serve_map_id = 0;      // ... addressed to this map id
  double snapshot_timeout_s = 5.0;
};

void describe(config::Schema& s, Options& o);

class MapReplica : public runtime::Component {
 public:
  MapReplica(runtime::Context ctx, Options o);
  void configure(dds::Executor& exec) override;
  void deactivate() override;

 private:
  void save();
  Options opt_;
  std::unique_ptr<live::ReplicaClient> client_;
  std::unique_ptr<live::QueryServer> queries_;
  uint64_t saved_version_ = 0;
};

runtime::ComponentSpec spec();

}  // namespace helimap::map_replica
