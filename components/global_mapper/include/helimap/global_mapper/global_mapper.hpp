// global_mapper (one per vehicle): applies its vehicle's LocalMapSnapshot
// boxes to the world-frame kd-tree (thesis §7.2), conglomerates at its own
// rate, saves the map atomically at an interval and at shutdown, reloads it
// at start, and sends MapDelta samples of the changed leaves to the merger
// under a lease from the locking arbiter (request -> grant -> delta -> ack ->
// release). Versions are (incarnation << 32 | tree version); the incarnation
// is bumped and saved at every start, so a restarted mapper resyncs fully.
// Every applied snapshot is journaled and the journal fsynced before a delta
// carrying it leaves, so a crash never takes back what the merger holds.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/core/link_budget.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/runtime/component.hpp"

namespace helimap::global_mapper {

struct Options {
  core::KdTreeOptions tree;
  int conglomerate_every = 4;  // conglomerate every N snapshots (thesis §9.1.2: a multiple of the update rate)
  bool apply_evicted = true;   // Set mode: apply the cells leaving the local grid
  std::string map_file;        // empty: "<state_dir>/vehicle<N>.hmap"
  std::string state_dir = "out/state";
  double save_interval_s = 5.0;
  double delta_period_s = 0.1;  // changes are offered as snapshots bring them, at most this often
  double lease_s = 3.0;         // requested lease
  double lock_timeout_s = 5.0;  // give up a request not granted in this time, retry later
  bool send_deltas = true;      // false: no merger (a single vehicle)
  double final_flush_s = 5.0;   // at shutdown: wait this long for the last delta to be acknowledged
  // the link to the site: budget_bytes_per_s 0 sends every change in one delta (the earlier protocol);
  // > 0 sends pieces in priority order within the budget (core/link_budget.hpp, docs/protocols.md)
  core::LinkBudgetOptions link;
  bool compress = false;  // leaves packed (byte-shuffled, zstd) instead of raw MapBox records
  // every applied snapshot is appended to <map_file>.journal, fsynced before a delta carrying it is
  // sent; replayed on top of the saved map at start, emptied at each save (false: what the merger
  // acknowledged since the last save is lost by a crash, and the restart's resync takes it back)
  bool journal = true;
};

void describe(config::Schema& s, Options& o);
// The mapping stage these options configure (what helimap-thesis runs offline).
core::GlobalStageOptions stageOptions(const Options& o);

class GlobalMapper : public runtime::Component {
 public:
  GlobalMapper(runtime::Context ctx, Options o);
  ~GlobalMapper() override;
  void configure(dds::Executor& exec) override;
  void deactivate() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The component's description for a process main or helimap-container: its
// own Options, their schema, and a factory.
runtime::ComponentSpec spec();

}  // namespace helimap::global_mapper
